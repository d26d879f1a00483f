# Paper preset: B.1 of the appendix; SAC's other settings are the library's defaults (docs/methods.md, B.1).
vae_model:
  latent: 8  # B.1
  kl_weight: 0.001  # B.1
  iterations: 3125000  # as C.1's VAE: 1,000 epochs (B.1 does not say)
  batch_size: 32  # as C.1
  lr: 0.0003  # RLKit's and SB3's default
  log_every: 500
  checkpoint_every: 20000
method:
  lr: 0.0003  # RLKit's and SB3's default
  env_steps: 600000  # B.1: 600 epochs of RLKit's 1,000 exploration steps
  layers: 6  # B.1
  gamma: 0.95  # B.1
  learning_starts: 1000  # RLKit's min_num_steps_before_training
  eval_every: 20010
  eval_goals: 20
  checkpoint_every: 10020
evaluation:
  n_gifs: 5
