# mass_scale 0: refused at load, not mid-flight in the simulator
# expect-exit: 2
# expect: :16: sim.disturbances.mass_scale: expected a positive number, found 0
version: 1
name: mass_scale_zero
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
sim:
  disturbances: {mass_scale: 0}
