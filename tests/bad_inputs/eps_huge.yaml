# eps 1.0e+308: larger than the world, not 'too close to the wall'
# expect-exit: 2
# expect: :14: eps: expected eps_lo + eps_hi smaller than the world box minus 2 d_q on every axis (9.460 m on NED x), found 1e+308 + 1e+308 m
version: 1
name: eps_huge
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 1.0e+308
