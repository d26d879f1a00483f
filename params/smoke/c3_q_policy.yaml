# Smoke preset: seconds per task, for the tests.
seeds: [0]
method:
  shooting_actions: 10
evaluation:
  eval_pairs: 50
  n_gifs: 1
