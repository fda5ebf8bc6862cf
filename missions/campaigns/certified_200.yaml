# The headline campaign: 200 random certified worlds x 4 controllers, the whole plan flown, with the
# uncertainty mix inside SP-PGC's assumptions (moderate mass error and payload, motor lag 20-50 ms against an
# assumed 30 ms, steady wind and a 1-cos gust, sensor noise up to the paper's case 6, 500 Hz or 1 kHz loop).
# Run (about 5 min on 2 cores): spgc campaign missions/campaigns/certified_200.yaml --out logs/campaigns/c200
# then: spgc campaign report logs/campaigns/c200
version: 1
name: certified_200
seed: 2024
sampling: random
cases: 200
controllers: [spgc, spgc-no-barrier, px4, se3]
duration: null          # the whole certified plan (about 7-9 s)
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
