# Smoke preset: seconds per task, for the tests.
tasks: [reach]  # one task: no path of its own per task (a3, a1, a2 and b5 run every task's env)
seeds: [0]
method:
  shooting_actions: 10
evaluation:
  eval_pairs: 50
  n_gifs: 1
