# se3 gains tuned by `spgc tune` (do not edit by hand: re-run it)
controller: se3
gains:
  kx: 20.8556
  kv: 18.1374
  kR: 247.498
  kW: 41.1644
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
  initial_objective: 0.3228
  best_objective: 0.0866
  seconds: null
  note: 'the first 16 evaluations of `spgc tune se3 --budget 40 --seed 1` (J logged at 0.1 mm), replayed through the same
    deterministic search to recover its best member after 16 evaluations: the machine could not finish 40 for every controller
    in the time there was'
initial_gains:
  kx: 6.5
  kv: 4.0
  kR: 220.0
  kW: 26.0
history:
- 0.3228
- 10.6637
- 10.203
- 0.3153
- 10.4213
- 0.2477
- 10.4167
- 0.3037
- 0.7519
- 10.666
- 0.1818
- 0.2577
- 10.4493
- 0.2873
- 0.0866
- 0.3068
