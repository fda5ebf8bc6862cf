# px4 gains tuned by `spgc tune` (do not edit by hand: re-run it)
controller: px4
gains:
  MPC_XY_P: 1.40801
  MPC_XY_VEL_P_ACC: 4.32356
  MPC_XY_VEL_I_ACC: 2.71642
  MPC_XY_VEL_D_ACC: 0.579596
  MPC_Z_P: 1.2851
  MPC_Z_VEL_P_ACC: 9.90025
  MPC_Z_VEL_I_ACC: 2.66635
  MC_ROLL_P: 5.71348
  MC_ROLLRATE_P: 0.263547
  MC_ROLLRATE_I: 0.739917
  MC_ROLLRATE_D: 0.00626096
search:
  method: scipy.optimize.differential_evolution, polish off, first member = the untuned default
  budget: 16
  evaluations: 16
  population: 8
  generations: 1
  seed: 1
  training: missions/campaigns/tuning_train.yaml
  training_digest: 62b34c26b88722d2
  training_cases: 5
  objective: max over training cases of the worst-axis max|e| (m); loss of control = 10
  initial_objective: 0.2798
  best_objective: 0.1181
  seconds: null
  note: 'the first 16 evaluations of `spgc tune px4 --budget 40 --seed 1` (J logged at 0.1 mm), replayed through the same
    deterministic search to recover its best member after 16 evaluations: the machine could not finish 40 for every controller
    in the time there was'
initial_gains:
  MPC_XY_P: 0.95
  MPC_XY_VEL_P_ACC: 1.8
  MPC_XY_VEL_I_ACC: 0.4
  MPC_XY_VEL_D_ACC: 0.2
  MPC_Z_P: 1.0
  MPC_Z_VEL_P_ACC: 4.0
  MPC_Z_VEL_I_ACC: 2.0
  MC_ROLL_P: 6.5
  MC_ROLLRATE_P: 0.15
  MC_ROLLRATE_I: 0.2
  MC_ROLLRATE_D: 0.003
history:
- 0.2798
- 0.2014
- 0.2324
- 0.2195
- 0.1393
- 0.157
- 0.6413
- 10.107
- 0.2906
- 0.1493
- 0.1392
- 0.1181
- 0.3509
- 0.1831
- 0.1787
- 0.1676
