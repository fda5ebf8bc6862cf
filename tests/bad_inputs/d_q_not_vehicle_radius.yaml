# d_q different from the simulated vehicle's radius
# expect-exit: 2
# expect: :15: d_q: expected the vehicle's radius sim.vehicle.radius = 0.27 m (set both to the same value; planner.margin adds clearance), found 0.35 m
version: 1
name: d_q_not_vehicle_radius
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
d_q: 0.35
