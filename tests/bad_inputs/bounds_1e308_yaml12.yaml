# 1e308 world bound (YAML 1.2 float: a number, not a text)
# expect-exit: 2
# expect: :8: world.bounds.hi: expected coordinates and sizes within +-1e+06 m, found 1e+308
version: 1
name: bounds_1e308_yaml12
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [1e308, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
