# Paper preset: A.1's ablations (CQL off; rewards (0, 1)), planned with Table 3's CEM.
ablations:
  variants: [no_cql, rewards_0_1]
evaluation:
  eval_pairs: 5000
  n_gifs: 5
