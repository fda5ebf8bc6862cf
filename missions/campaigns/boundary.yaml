# Where SP-PGC's guarantee ends: one factor at a time from the nominal point (the first value of each list),
# on the same `cases` certified worlds, SP-PGC only. spgc campaign report shows the boundary table.
# Run: spgc campaign missions/campaigns/boundary.yaml --out logs/campaigns/boundary
version: 1
name: boundary
seed: 5
sampling: sweep
cases: 4
controllers: [spgc]
duration: 6.0
eps: 0.05
uncertainty:
  control_rate_hz: [1000, 500, 250, 200, 125, 100]   # zero-order hold between samples
  noise_scale: [0, 1, 2, 4, 8]                       # x the paper's case-6 noise (5 mm position sigma ...)
  motor_tau: [0.03, 0.05, 0.08, 0.12]                 # the controller assumes 30 ms
  mass_scale: [1.0, 1.3, 1.6, 1.8]                    # thrust/weight 2.17 / scale: 2.17, 1.67, 1.36, 1.21
  gust_speed: [0, 2, 4, 6, 8]                         # 1-cos over 0.5 s at t = 3 s
  gust_shape: one_minus_cos
  gust_t: 3.0
  gust_duration: 0.5
