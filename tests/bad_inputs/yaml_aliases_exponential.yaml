# nested YAML aliases (a 'billion laughs' file): refused at once, never walked 10^9 times
# expect-exit: 2
# expect: :13: sim.a0: expected one of vehicle, disturbances, sensors, rate_hz, seed, found unknown key 'a0'
version: 1
name: yaml_aliases_exponential
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
sim:
  a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
  a1: &a1 [*a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0]
  a2: &a2 [*a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1]
  a3: &a3 [*a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2]
  a4: &a4 [*a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3]
  a5: &a5 [*a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4]
  a6: &a6 [*a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5]
  a7: &a7 [*a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6]
  a8: &a8 [*a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7]
