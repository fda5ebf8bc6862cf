# An obstacle wholly outside the world (written z-down in an ENU mission: it sits under the floor)
# expect-exit: 2
# expect: :10: world.obstacles[0]: expected an obstacle reaching into the world box (NED [0.0, 0.0, -4.0] .. [10.0, 10.0, 0.0]), found it wholly outside, at NED [4.0, 4.0, 0.0] .. [6.0, 5.0, 3.0] (a typo, or the other frame?)
version: 1
name: obstacle_outside_world
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, -3], hi: [5, 6, 0]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
