"""Robot-arm cases of the paper (Example 2, Sections V-A and VI) on the SAME SP-PGC core as the drone.

    spgc arm missions/arm_task1.yaml            # 2-DoF, drifting tool, Task 1 (20 s at 1 kHz)
    spgc arm missions/arm_weld_960g.yaml --plot figs
    spgc arm missions/arm_weld_960g.yaml --push-limit --gbar-scale 1 0.5

Pieces: ``case`` (the mission's ``arm`` node as dataclasses), ``reference`` (task circles),
``region`` (the planner's certificate on the mission's 2-D world), ``runner`` (plant + sensing + the shared
``spgc_drone.control.position.SPGCController``; no arm-specific law), ``comparison`` (Jacobian-transpose PD
that needs the kinematics and the nominal tool), ``metrics``, ``log`` (MCAP), ``figures``, ``studies``
(push limits, variants), ``api.run_arm_mission`` (what ``spgc arm`` and ``spgc fly`` call).

The controller sees only the tool-tip position, its derivatives and the torques it applied.

Differentiation (``arm.sensing``), a documented choice:
- ``exact``: the plant's exact tip velocity and acceleration (noise-free studies, the paper's simulation).
- ``svf`` (default when there is noise): 3rd-order state-variable filter w_c^3/(s + w_c)^3, exact ZOH, with
  the measured (unfiltered) position kept for e1. With 0.1 mm noise on the 3-DoF arm the cutoff decides
  pass or fail: filter lag destabilises the acceleration loop, and the cutoff must rise as gbar or the load
  falls. Measured here (5.5 s runs, seed 7): paper gbar without push, 20 Hz diverges at 0 g, 30 Hz holds
  0 g and 960 g (max 1.3 mm, RMS 0.9 mm); gbar x 0.5 with the 2 N m push, 20 and 30 Hz diverge at 0 g,
  50 Hz holds 0 g and 960 g (max 6.1 / 7.5 mm, RMS 4 mm).
- ``backward``: raw differences. The accumulation tau = tau_0 + du sums the noise's second differences back,
  so it tracks, but the torque chatters (RMS increment per sample tens of times the SVF's); not for hardware.
- ``levant``: Levant's robust exact differentiator, for comparison. With 0.1 mm noise it held 960 g (L = 50:
  max 1.8 mm, paper gbar) but diverged at 0 g for every L tried (0.5 to 200); not recommended here.
u_0 is NOT filtered through the same filter (the usual INDI "synchronisation"): with these gains it turns
the per-sample accumulation into a slow integrator and destabilises the loop.
"""
