# Smoke preset: a few updates per task, for the tests.
method:
  iterations: 6
  log_every: 2
  checkpoint_every: 3
  diagnostics_every: 10
  diagnostics_pairs: 100
evaluation:
  eval_pairs: 50
