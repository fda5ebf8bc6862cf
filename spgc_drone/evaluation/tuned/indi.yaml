# indi gains tuned by `spgc tune` (do not edit by hand: re-run it)
controller: indi
gains:
  kx: 44.4948
  kv: 16.6311
  ki: 23.9248
  kj: 0.00620808
  att_kp: 634.509
  att_kd: 73.0469
  filter_hz: 56.1021
search:
  method: scipy.optimize.differential_evolution, polish off, first member = the untuned default
  budget: 40
  evaluations: 40
  population: 8
  generations: 4
  seed: 1
  training: missions/campaigns/tuning_train.yaml
  training_digest: 62b34c26b88722d2
  training_cases: 5
  objective: max over training cases of the worst-axis max|e| (m); loss of control = 10
  initial_objective: 0.00548447
  best_objective: 0.00344843
  seconds: 81.1
initial_gains:
  kx: 37.0
  kv: 12.0
  ki: 0.0
  kj: 0.0
  att_kp: 220.0
  att_kd: 26.0
  filter_hz: 25.0
history:
- 0.00548447
- 10.4293
- 0.036255
- 10.5643
- 10.0943
- 0.186192
- 10.5803
- 0.0113002
- 0.574447
- 10.2633
- 0.310882
- 10.5297
- 10.501
- 0.00600012
- 10.5743
- 10.3843
- 0.00709212
- 10.3683
- 0.00651217
- 0.00833535
- 0.0037237
- 0.730239
- 0.561531
- 0.0204264
- 10.5137
- 0.00700917
- 0.00615924
- 10.0507
- 0.00772406
- 0.0037961
- 10.5923
- 10.1043
- 0.00381957
- 0.00344843
- 10.231
- 10.2347
- 0.00543386
- 0.120491
- 0.0150514
- 0.00688262
