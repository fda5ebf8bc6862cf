# infinite sphere radius
# expect-exit: 2
# expect: :11: world.obstacles[1].radius: expected a finite number, found .inf (float)
version: 1
name: radius_inf
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: .inf}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
