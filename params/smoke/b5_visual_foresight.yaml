# Smoke preset: seconds per task, for the tests.
evaluation:
  n_gifs: 1
