# Smoke preset: seconds per task, for the tests.
tasks: [reach]  # one task: no path of its own per task (a3, a1, a2 and b5 run every task's env)
seeds: [0]
method:
  iterations: 6
  log_every: 2
  checkpoint_every: 3
evaluation:
  eval_pairs: 50
  n_gifs: 1
