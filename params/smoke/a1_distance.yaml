# Smoke preset: a few updates per task, for the tests.
tasks: [reach, push, door]
seeds: [0]
episodes: 40  # the a3 smoke dataset
iterations: 6
log_every: 2
checkpoint_every: 3
eval_pairs: 50
