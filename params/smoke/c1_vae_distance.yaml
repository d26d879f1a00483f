# Smoke preset: seconds per task, for the tests.
seeds: [0]
method:
  iterations: 6
  log_every: 2
  checkpoint_every: 3
evaluation:
  eval_pairs: 50
  n_gifs: 1
