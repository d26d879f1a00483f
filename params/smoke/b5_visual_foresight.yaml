# Smoke preset: seconds per task, for the tests.
evaluation:
  eval_pairs: 50
  n_gifs: 1
