# indi gains tuned by `spgc tune` (do not edit by hand: re-run it)
controller: indi
gains:
  kx: 37.0
  kv: 12.0
  ki: 0.0
  kj: 0.0
  att_kp: 220.0
  att_kd: 26.0
  filter_hz: 25.0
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
  initial_objective: 0.0055
  best_objective: 0.0055
  seconds: null
  note: 'the first 16 evaluations of `spgc tune indi --budget 40 --seed 1` (J logged at 0.1 mm), replayed through the same
    deterministic search to recover its best member after 16 evaluations: the machine could not finish 40 for every controller
    in the time there was'
initial_gains:
  kx: 37.0
  kv: 12.0
  ki: 0.0
  kj: 0.0
  att_kp: 220.0
  att_kd: 26.0
  filter_hz: 25.0
history:
- 0.0055
- 10.4293
- 0.0363
- 10.5643
- 10.0943
- 0.1862
- 10.5803
- 0.0113
- 0.5744
- 10.2633
- 0.3109
- 10.5297
- 10.501
- 0.006
- 10.5743
- 10.3843
