# Smoke preset: seconds per task, for the tests.
eval_goals: 2  # fewer goals than the main runs: compared on the goals both ran
tasks: [door]
evaluation:
  eval_pairs: 50
  n_gifs: 1
