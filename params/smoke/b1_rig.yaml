# Smoke preset: seconds per task, for the tests.
tasks: [reach]  # one task: no path of its own per task (a3, a1, a2 and b5 run every task's env)
seeds: [0]
vae_model:
  iterations: 6
  log_every: 2
  checkpoint_every: 3
method:
  env_steps: 120
  learning_starts: 60
  eval_every: 60
  eval_goals: 1
  checkpoint_every: 60
evaluation:
  n_gifs: 1
