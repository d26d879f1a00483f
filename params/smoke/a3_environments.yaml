# Smoke preset: seconds per task, for the tests.
seeds: [0]
evaluation:
  workers: 2
  n_gifs: 1
