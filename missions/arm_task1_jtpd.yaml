# Section V-A, Task 1: 2-DoF arm in the vertical plane, drifting tool (comparison case, conventional Cartesian PD).
# Tool l_t = l_t0 - 0.002 t, q_t = q_t0 - 0.002 t; q(0) = 0, tau(0) = 0; 1 kHz; the paper's gains for all tasks.
# Arm preset vertical_2dof_115: 1.15 m links (1 m links cannot reach the circles, see sim/arm/params.py).
version: 1
name: arm_task1_jtpd
kind: arm
seed: 1
# Restricted working region of the tool tip in the arm plane (the planner's certificate proves the
# eps box around the circle stays inside it).
world:
  bounds: {lo: [1.55, -0.55], hi: [2.65, 0.55]}
arm:
  preset: vertical_2dof_115
  q0: [0.0, 0.0]
  tool: {length0: 0.2, angle0: 0.5235987755982988, length_rate: -0.002, angle_rate: -0.002}   # q_t0 = pi/6
  reference: {center: [2.1, 0.0], radius: 0.2, omega: 1.0, phase: 0.0}
  duration: 20.0
  gains:
    gbar: [[10.0, 0.0], [0.0, 10.0]]
    L1: [1.0, 1.0]
    L2: [2.0, 2.0]
    eps_lo: [0.3, 0.3]
    eps_hi: [0.3, 0.3]
  rate_hz: 1000.0
  controller: jt_pd   # comparison: Jacobian-transpose PD with the NOMINAL tool (needs kinematics)
  comparison: {kp: [3000.0, 3000.0], kd: [150.0, 150.0]}
