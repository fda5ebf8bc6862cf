# Paper world 1 with `eps: auto`: the planner inflates by the bound the controller attains in the envelope below
# (the paper's loop "the controller's attainable bound is considered in the safe planning algorithm").
# `spgc envelope missions/paper_world_1_auto.yaml` runs the falsification search and keeps its result under
# logs/envelope/; `spgc fly` reuses it (or runs the search first) and logs the envelope and the search.
# Frame ENU as in the paper. Schema reference: missions/README.md.
version: 1
name: paper_world_1_auto
kind: quadrotor
frame: enu
seed: 1
world:
  bounds: {lo: [0.0, -10.0, 0.0], hi: [20.0, 10.0, 6.0]}
  generator:            # seeded forest: the same seed always gives the same world
    type: forest
    n_cylinders: 12     # vertical pillars standing on the floor
    n_boxes: 12         # blocks standing on the floor
    n_spheres: 6        # floating balls
    radius: [0.2, 0.6]  # pillar radius range (m)
    height: [4.0, 6.0]  # pillar height range (m)
    box_half_lo: [0.3, 0.3, 0.5]
    box_half_hi: [1.5, 1.5, 2.5]
    sphere_radius: [0.3, 1.0]
    clearance: 1.5      # no obstacle closer than this to start or goal (m)
start: [1.0, 0.0, 5.0]  # the paper's p_0 = (1, 0, 5)
goal: [16.0, 5.0, 2.0]
eps: auto               # the bound the envelope search below finds (spgc envelope), plus its margin
d_q: 0.27               # centre of mass to rotor tip (m)
limits: {v_max: 2.0, a_max: 2.0, j_max: 5.0}
controller:
  preset: paper         # L1 = 0.25, L2 = 8 (gbar in newton units, see README "Units of gbar")
  mode: torque
connection: {lockstep: true}
logging: {dir: logs}
duration_hold: 2.0      # hover at the goal before landing (s)
envelope:               # what the vehicle must be ready for (the 200-world campaign's ranges)
  wind: {speed: [0.0, 3.0]}           # steady wind (m/s), any horizontal heading
  gust:                               # one discrete gust on top, at any time and heading
    speed: [0.0, 2.0]                 # m/s
    rate: [1.0, 8.0]                  # peak rate of change (m/s^2): sets the rise time
    shapes: [one_minus_cos, ramp]
  mass_scale: [0.85, 1.15]            # x the vehicle's mass, unknown to the controller
  payload: [0.0, 0.3]                 # kg attached at any time
  motor_tau: [0.02, 0.05]             # motor lag (s); the controller assumes 30 ms
  noise_scale: [0.0, 1.0]             # x the paper's case-6 sensor noise
  control_rate_hz: [500, 1000]
  search: {method: de, budget: 256, seed: 0, margin: 0.25, eps_start: 0.05, rounds: 2}
