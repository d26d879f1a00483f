# Smoke preset: the whole B.4 pipeline in seconds per task, for the tests.
seeds: [0]
method:
  iterations: 6
  graph_size: 20
evaluation:
  eval_pairs: 100
  n_gifs: 1
