# Smoke preset: seconds per task, for the tests.
evaluation:
  workers: 2
  n_gifs: 1
