# Paper preset: C.1 of the appendix, planned with Table 3's CEM.
method:
  latent: 256  # C.1
  kl_weight: 1.0e-05  # C.1
  iterations: 3125000  # C.1: 1,000 epochs
  batch_size: 32  # C.1
  lr: 0.0003  # C.1: as the Q-distance (Table 2)
  log_every: 500
  checkpoint_every: 20000
evaluation:
  eval_pairs: 5000
  n_gifs: 5
