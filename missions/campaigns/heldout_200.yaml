# Held-out comparison on 200 worlds: the 200 scenarios of certified_200.yaml (same seed 2024, world seeds
# 0-199, same uncertainty draws), none of which the tuner saw (it trains on world seeds 10000-10004, draw
# seed 16), flown by SP-PGC's default (with and without the barrier), the untuned baselines (shipped gains)
# and the INDI peer and the baselines with the gains `spgc tune` found on missions/campaigns/tuning_train.yaml
# (40 evaluations each).
# Run: spgc campaign missions/campaigns/heldout_200.yaml --out logs/campaigns/heldout_200
# then: spgc campaign report logs/campaigns/heldout_200
version: 1
name: heldout_200
seed: 2024
sampling: random
cases: 200
controllers: [spgc, spgc-no-barrier, indi, px4, se3, indi-tuned, px4-tuned, se3-tuned]
duration: null          # the whole certified plan (10-17 s)
world:                  # NED; a 14 x 12 x 5 m forest of 12 obstacles per world
  bounds_lo: [0.0, -6.0, -5.0]
  bounds_hi: [14.0, 6.0, 0.0]
  n_cylinders: 6
  n_boxes: 4
  n_spheres: 2
  start: [1.0, 0.0, -2.0]
  goal: [13.0, 2.0, -2.5]
eps: 0.05
d_q: 0.27
limits: {v_max: 2.0, a_max: 2.0, j_max: 5.0}
uncertainty:
  mass_scale: {lo: 0.85, hi: 1.15}
  payload_mass: {lo: 0.0, hi: 0.3}
  payload_t: 2.0
  motor_tau: {lo: 0.02, hi: 0.05}
  wind_speed: {lo: 0.0, hi: 3.0}
  gust_speed: {lo: 0.0, hi: 2.0}
  gust_t: 3.0
  gust_shape: one_minus_cos
  gust_duration: 1.0
  noise_scale: [0.0, 0.5, 1.0]
  control_rate_hz: [500, 1000]
