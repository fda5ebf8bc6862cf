# Section VI: 3-DoF welding/cutting circle, horizontal plane. Load 960 g, 2 N m push on joint 1 for 0.3 s
# at 10 s with the paper's gbar: EXPECTED TO FAIL (the box breaks, the barrier turns it into a divergence;
# the largest push these gains hold is about 1 N m, see arm_weld_960g_push1 and push2_half_gbar).
# x1(0) = (0.88, 0) from the bent pose q(0) = (-0.594, 1.188, -0.594) (q = 0 would be the stretched
# singularity the circle returns to every lap); u(0) = 0; 1 kHz. Circle r = 0.05 m, period 20 s.
version: 1
name: arm_weld_960g_push2
kind: arm
seed: 7
# Restricted working region of the tool tip in the arm plane, obstacles inflated by eps = 0.01: the
# planner's certificate proves the eps box around the circle stays inside it.
world:
  bounds: {lo: [0.765, -0.065], hi: [0.895, 0.065]}
  obstacles:
    - {type: box, lo: [0.81, -0.02], hi: [0.85, 0.02]}   # the clamp inside the cut circle
arm:
  preset: horizontal_3dof
  q0: [-0.594, 1.188, -0.594]
  payload_mass: 0.96
  reference: {center: [0.83, 0.0], radius: 0.05, omega: 0.3141592653589793, phase: 0.0}
  duration: 25.0
  gains:
    gbar: [[120.0, 0.0, 0.0], [0.0, 120.0, 80.0]]
    L1: [0.1, 0.1]
    L2: [20.0, 20.0]
    eps_lo: [0.01, 0.01]
    eps_hi: [0.01, 0.01]
  sensing: {differentiator: exact}
  pushes: [{t_start: 10.0, duration: 0.3, torque: [2.0, 0.0, 0.0]}]   # external torque on joint 1
  rate_hz: 1000.0
