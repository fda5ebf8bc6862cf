# a hold of 1.0e+308 s (it would also ask for an infinite log folder)
# expect-exit: 2
# expect: :15: duration_hold: expected a time from 0 to 3600 s, found 1e+308
version: 1
name: duration_hold_huge
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
duration_hold: 1.0e+308
