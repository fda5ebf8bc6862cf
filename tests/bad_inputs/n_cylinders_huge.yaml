# 10^8 generated pillars: a stated limit, not minutes of silence
# expect-exit: 2
# expect: :9: world.generator: expected at most 5000 obstacles in a world (listed and generated), found 100000020
version: 1
name: n_cylinders_huge
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  generator: {n_cylinders: 100000000}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
