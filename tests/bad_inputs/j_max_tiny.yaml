# j_max 1.0e-300: a reference of 1e100 s
# expect-exit: 3
# expect: :15: limits: mission refused: the limits 2 m/s, 2 m/s^2, 1e-300 m/s^3 stretch this
version: 1
name: j_max_tiny
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
limits: {j_max: 1.0e-300}
