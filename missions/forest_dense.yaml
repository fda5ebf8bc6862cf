# Dense forest: 45 floor-to-ceiling pillars and 8 blocks in 20 m x 20 m x 6 m (ENU), about 0.11 pillars per m^2.
# The planner has to thread the reference between trunks; eps = 0.05 m, d_q = 0.27 m.
version: 1
name: forest_dense
kind: quadrotor
frame: enu
seed: 11
world:
  bounds: {lo: [0.0, -10.0, 0.0], hi: [20.0, 10.0, 6.0]}
  generator:
    type: forest
    n_cylinders: 45
    n_boxes: 8
    n_spheres: 0
    radius: [0.2, 0.45]
    height: [6.0, 6.0]          # every pillar reaches the ceiling: no way over the top
    box_half_lo: [0.3, 0.3, 1.0]
    box_half_hi: [1.0, 1.0, 3.0]
    clearance: 1.2
start: [1.0, 0.0, 2.0]
goal: [18.0, 1.0, 2.0]
eps: 0.05
d_q: 0.27
limits: {v_max: 1.5, a_max: 2.0, j_max: 5.0}
controller: {preset: default, mode: torque}
duration_hold: 2.0
