# Narrow gap flown with the time-varying bound: eps(t) from the corridor's k(t) = b(t) - p_d(t) - d_q, the
# mission's eps = 0.05 its floor (what the gap, the climb and the descent are certified for), and an 8 m/s
# sideways step gust in the wide part before the wall. A constant eps = 0.3 is refused here (see narrow_gap.yaml);
# with the corridor bound the wide parts get more than that. Compare with a constant eps:
#   python -m spgc_drone.evaluation.tvbound_compare missions/narrow_gap_corridor.yaml --preset paper --eps 0.3
version: 1
name: narrow_gap_corridor
kind: quadrotor
frame: ned
seed: 0
world:
  bounds: {lo: [0.0, -5.0, -4.0], hi: [16.0, 5.0, 0.0]}
  obstacles:
    - {type: box, lo: [7.0, -5.0, -4.0], hi: [8.0, -0.55, 0.0]}    # wall, west of the window
    - {type: box, lo: [7.0, 0.55, -4.0], hi: [8.0, 5.0, 0.0]}      # wall, east of the window
    - {type: box, lo: [7.0, -0.55, -1.45], hi: [8.0, 0.55, 0.0]}   # below the window (sill at 1.45 m)
    - {type: box, lo: [7.0, -0.55, -4.0], hi: [8.0, 0.55, -2.55]}  # above the window (lintel at 2.55 m)
    - {type: cylinder, center: [4.0, -1.5], radius: 0.4, z: [-4.0, 0.0]}
    - {type: sphere, center: [11.0, 1.0, -2.0], radius: 0.6}
start: [2.0, 3.0, -2.0]
goal: [14.0, -3.0, -1.5]
eps: 0.05
bound: corridor
d_q: 0.27
limits: {v_max: 1.5, a_max: 2.0, j_max: 5.0}
duration_hold: 2.0
sim:
  disturbances:
    gusts: [{t_start: 9.0, velocity: [0.0, 8.0, 0.0], shape: step}]
