# Smoke preset: seconds per task, for the tests.
tasks: [reach, push, door]
seeds: [0]
episodes: 40
n_goals: 4
iterations: 6
log_every: 2
checkpoint_every: 3
eval_pairs: 50
n_gifs: 1
