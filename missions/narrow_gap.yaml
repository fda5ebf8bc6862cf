# Narrow gap: a wall across the world with one 1.1 m x 1.1 m window (NED frame, z down, altitudes negative).
# eps = 0.05 fits: the vehicle box needs 2 (d_q + eps) = 0.64 m plus the planner's 2 x 0.03 m margin.
# eps = 0.3 cannot fit, by any planner: 2 (0.27 + 0.3) = 1.14 m > 1.1 m; try
#   spgc plan missions/narrow_gap.yaml --eps 0.3      (refused before take-off: goal unreachable)
version: 1
name: narrow_gap
kind: quadrotor
frame: ned
seed: 0
world:
  bounds: {lo: [0.0, -5.0, -4.0], hi: [16.0, 5.0, 0.0]}
  obstacles:
    - {type: box, lo: [7.0, -5.0, -4.0], hi: [8.0, -0.55, 0.0]}    # wall, west of the window
    - {type: box, lo: [7.0, 0.55, -4.0], hi: [8.0, 5.0, 0.0]}      # wall, east of the window
    - {type: box, lo: [7.0, -0.55, -1.45], hi: [8.0, 0.55, 0.0]}   # below the window (sill at 1.45 m)
    - {type: box, lo: [7.0, -0.55, -4.0], hi: [8.0, 0.55, -2.55]}  # above the window (lintel at 2.55 m)
    - {type: cylinder, center: [4.0, -1.5], radius: 0.4, z: [-4.0, 0.0]}
    - {type: sphere, center: [11.0, 1.0, -2.0], radius: 0.6}
start: [2.0, 3.0, -2.0]
goal: [14.0, -3.0, -1.5]
eps: 0.05
d_q: 0.27
limits: {v_max: 1.5, a_max: 2.0, j_max: 5.0}
duration_hold: 2.0
