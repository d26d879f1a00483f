# Smoke preset: seconds per task, for the tests.
tasks: [reach, push, door]
seeds: [0]
episodes: 40
n_goals: 4
vae_iterations: 6
log_every: 2
vae_checkpoint_every: 3
env_steps: 120
learning_starts: 60
curve_every: 60
curve_goals: 1
checkpoint_every: 60
n_gifs: 1
