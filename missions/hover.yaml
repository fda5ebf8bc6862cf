# Hello mission: take off to 1.5 m, hover, hop 2 m east, hover, land. One pillar to look at (ENU).
version: 1
name: hover
description: take off, hover, short hop
kind: quadrotor
frame: enu
seed: 0
world:
  bounds: {lo: [0.0, 0.0, 0.0], hi: [10.0, 10.0, 4.0]}
  obstacles:
    - {type: cylinder, center: [6.0, 8.0], radius: 0.3, z: [0.0, 3.0]}
start: [4.0, 5.0, 1.5]
goal: [6.0, 5.0, 1.5]
eps: 0.05
d_q: 0.27
limits: {v_max: 1.0, a_max: 1.0, j_max: 3.0}
controller: {preset: default, mode: torque}
connection: {lockstep: true}
logging: {dir: logs}
duration_hold: 3.0
