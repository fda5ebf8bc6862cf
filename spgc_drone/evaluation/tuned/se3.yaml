# se3 gains tuned by `spgc tune` (do not edit by hand: re-run it)
controller: se3
gains:
  kx: 93.3146
  kv: 7.10359
  kR: 70.0176
  kW: 27.9737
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
  initial_objective: 0.322834
  best_objective: 0.0329303
  seconds: 159.2
initial_gains:
  kx: 6.5
  kv: 4.0
  kR: 220.0
  kW: 26.0
history:
- 0.322834
- 10.6637
- 10.203
- 0.315348
- 10.4213
- 0.24767
- 10.4167
- 0.303735
- 0.751869
- 10.666
- 0.18179
- 0.257674
- 10.4493
- 0.287316
- 0.086584
- 0.306815
- 0.728262
- 10.6313
- 10.31
- 0.0918531
- 0.216697
- 0.282819
- 10.2943
- 0.186336
- 0.271976
- 0.0465967
- 10.215
- 0.0879502
- 0.332719
- 0.0696712
- 0.472895
- 0.0724542
- 0.423222
- 10.3357
- 0.293233
- 0.143376
- 0.0329303
- 0.0848852
- 10.619
- 0.202207
