# Paper preset: B.3 of the appendix.
method:
  iterations: 3125000  # B.3: 1,000 epochs
  batch_size: 32  # B.3
  lr: 0.0003  # B.3: as the Q-distance (Table 2)
  log_every: 500
  checkpoint_every: 20000
evaluation:
  eval_pairs: 5000
  n_gifs: 5
