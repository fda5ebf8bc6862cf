# The same kind of cases flown end to end over MAVLink (take-off, offboard, track, land) on the in-memory
# lockstep autopilot, one flight per case (about 10 s each). Disturbance times count from the simulator's start.
# Run: spgc campaign missions/campaigns/lockstep_smoke.yaml --out /tmp/lockstep && spgc campaign report /tmp/lockstep
version: 1
name: lockstep_smoke
seed: 3
sampling: random
cases: 2
runner: lockstep
controllers: [spgc, px4]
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
