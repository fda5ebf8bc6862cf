# limits 1.0e+308: a 10 m path flown in no time
# expect-exit: 2
# expect: :15: limits.v_max: expected at most 50, found 1e+308
version: 1
name: limits_huge
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
limits: {v_max: 1.0e+308, a_max: 1.0e+308, j_max: 1.0e+308}
