# Paper Section V-B, random environment 5 of 6: a 20 m x 20 m quadrotor world with 30 obstacles.
# The world is 6 m tall (not 5 m) so that the paper's start (1, 0, 5) z-up keeps 1 m below the ceiling.
# Frame ENU (x east, y north, z up) as in the paper; the loader converts everything to NED once.
version: 1
name: paper_world_5
kind: quadrotor
frame: enu
seed: 5
world:
  bounds: {lo: [0.0, -10.0, 0.0], hi: [20.0, 10.0, 6.0]}
  generator:            # seeded forest: the same seed always gives the same world
    type: forest
    n_cylinders: 12     # vertical pillars standing on the floor
    n_boxes: 12         # blocks standing on the floor
    n_spheres: 6        # floating balls
    radius: [0.2, 0.6]  # pillar radius range (m)
    height: [4.0, 6.0]  # pillar height range (m)
    box_half_lo: [0.3, 0.3, 0.5]
    box_half_hi: [1.5, 1.5, 2.5]
    sphere_radius: [0.3, 1.0]
    clearance: 1.5      # no obstacle closer than this to start or goal (m)
start: [1.0, 0.0, 5.0]  # the paper's p_0 = (1, 0, 5)
goal: [17.0, -3.0, 4.0]
eps: 0.05               # the controller's guaranteed bound (m) per axis; also {lo: .., hi: ..}
d_q: 0.27               # centre of mass to rotor tip (m)
limits: {v_max: 2.0, a_max: 2.0, j_max: 5.0}
controller:
  preset: paper         # L1 = 0.25, L2 = 8 (gbar in newton units, see README "Units of gbar")
  mode: torque
connection: {lockstep: true}
logging: {dir: logs}
duration_hold: 2.0      # hover at the goal before landing (s)
