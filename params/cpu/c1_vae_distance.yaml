# cpu preset: C.1's model, fewer updates.
seeds: [0]
eval_goals: 20  # an ablation: the first 20 test goals
method:
  iterations: 6000
