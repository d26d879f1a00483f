# Paper preset: B.1 of the appendix; SAC's other settings are the library's defaults (README, B.1).
tasks: [reach, push, door]
seeds: [0, 1, 2, 3, 4]
episodes: 10000  # A.3
n_goals: 100  # A.3
latent: 8  # B.1
kl_weight: 0.001  # B.1
vae_iterations: 3125000  # as C.1's VAE: 1,000 epochs (B.1 does not say)
vae_batch_size: 32  # as C.1
lr: 0.0003  # RLKit's and SB3's default
env_steps: 600000  # B.1: 600 epochs of RLKit's 1,000 exploration steps
layers: 6  # B.1
gamma: 0.95  # B.1
learning_starts: 1000  # RLKit's min_num_steps_before_training
curve_every: 20010
curve_goals: 20
checkpoint_every: 10020
log_every: 500
vae_checkpoint_every: 20000
n_gifs: 5
device: auto
