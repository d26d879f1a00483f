# Paper preset: C.2 of the appendix, planned with Table 3's CEM.
method:
  maxdist: 10  # C.2
  iterations: 3125000  # C.2: 1,000 epochs
  batch_size: 32  # C.2
  lr: 0.0003  # C.2: as the Q-distance (Table 2)
  log_every: 500
  checkpoint_every: 20000
evaluation:
  eval_pairs: 5000
  n_gifs: 5
