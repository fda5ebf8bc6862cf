# a word for the steady wind, which takes a number or a list of 3
# expect-exit: 2
# expect: :17: sim.disturbances.wind: expected a number or a list of 3 numbers, found str 'fast'
version: 1
name: wind_a_word
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
sim:
  disturbances:
    mass_scale: 1.0
    wind: fast
