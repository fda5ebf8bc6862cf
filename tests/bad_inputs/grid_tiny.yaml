# planner.grid 1e-6 (YAML 1.2 float): 4e20 grid nodes
# expect-exit: 2
# expect: :15: planner.grid: expected a grid of at most 8,000,000 nodes over this 10 x 10 x 4 m world (a spacing of 0.0387 m or more), found 1e-06 m (4e+20 nodes)
version: 1
name: grid_tiny
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
planner: {grid: 1e-6}
