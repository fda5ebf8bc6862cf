# A tiny campaign (a few seconds on 2 cores): 3 random worlds x 4 controllers, short flights.
# Run: spgc campaign missions/campaigns/smoke.yaml --out /tmp/smoke && spgc campaign report /tmp/smoke
version: 1
name: smoke
seed: 1
sampling: random
cases: 3
controllers: [spgc, spgc-no-barrier, px4, se3]
duration: 1.5
world:
  bounds_lo: [0.0, -4.0, -4.0]    # NED
  bounds_hi: [8.0, 4.0, 0.0]
  n_cylinders: 3
  n_boxes: 2
  n_spheres: 0
  start: [1.0, 0.0, -2.0]
  goal: [7.0, 1.0, -2.0]
eps: 0.05
uncertainty:
  mass_scale: {lo: 0.9, hi: 1.1}
  wind_speed: {lo: 0.0, hi: 2.0}
  noise_scale: [0.0, 1.0]
  control_rate_hz: [500, 1000]
