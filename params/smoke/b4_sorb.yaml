# Smoke preset: the whole B.4 pipeline in seconds per task, for the tests.
tasks: [reach]  # one task: no path of its own per task (a3, a1, a2 and b5 run every task's env)
seeds: [0]
method:
  iterations: 6
  graph_size: 20
evaluation:
  eval_pairs: 100
  n_gifs: 1
