# The training set of `spgc tune`: 5 random certified worlds that no comparison campaign flies (world seeds
# 10000-10004; the comparisons fly 0-199) with the uncertainty mix of certified_200.yaml drawn from another
# seed (16 instead of 2024), the first 3 s of each plan (the 1-cos gust runs from 1.5 to 2.5 s, while the
# vehicle accelerates along the plan). Each tuning evaluation flies every case with the candidate gains.
# Run: spgc tune se3 --budget 40 --seed 1 --out spgc_drone/evaluation/tuned/se3.yaml (what the shipped files hold).
version: 1
name: tuning_train
seed: 16
sampling: random
cases: 5
controllers: [px4, se3, indi]
duration: 3.0
world:
  bounds_lo: [0.0, -6.0, -5.0]
  bounds_hi: [14.0, 6.0, 0.0]
  n_cylinders: 6
  n_boxes: 4
  n_spheres: 2
  start: [1.0, 0.0, -2.0]
  goal: [13.0, 2.0, -2.5]
  seed_offset: 10000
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
  gust_t: 1.5
  gust_shape: one_minus_cos
  gust_duration: 1.0
  noise_scale: [0.0, 0.5, 1.0]
  control_rate_hz: [500, 1000]
