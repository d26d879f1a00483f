# cpu preset: B.1's method and values, far fewer online steps (paper: 600,000) and VAE updates.
tasks: [reach, push, door]
seeds: [0]
episodes: 3000
n_goals: 100
vae_iterations: 3000
env_steps: 6000  # 200 episodes
learning_starts: 1000  # RLKit's min_num_steps_before_training
curve_every: 1500
curve_goals: 20
checkpoint_every: 1500
log_every: 50
vae_checkpoint_every: 1000
n_gifs: 3
