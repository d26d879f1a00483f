# cpu preset: C.3 on the a1 record's Q-learning, fewer updates.
seeds: [0]  # an ablation: one seed (its policies act on all 100 goals)
method:
  iterations: 3000
