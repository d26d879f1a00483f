# cpu preset: B.1's method, with far fewer online steps and VAE updates.
seeds: [0]  # smoke-scale online training: one seed (the tables mark it)
vae_model:
  iterations: 3000
method:
  env_steps: 6000
  eval_every: 1500
  checkpoint_every: 1500
