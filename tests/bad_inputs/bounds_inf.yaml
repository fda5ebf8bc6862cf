# infinite world bound
# expect-exit: 2
# expect: :8: world.bounds.hi[0]: expected a finite number, found .inf (float)
version: 1
name: bounds_inf
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [.inf, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
