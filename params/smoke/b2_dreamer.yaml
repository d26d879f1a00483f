# Smoke preset: seconds per task, for the tests.
tasks: [reach]  # one task: no path of its own per task (a3, a1, a2 and b5 run every task's env)
seeds: [0]
method:
  iterations: 4
  batch_size: 4
  batch_length: 10
  log_every: 2
  checkpoint_every: 2
evaluation:
  curve_every: 2
  curve_goals: 1
  n_gifs: 1
