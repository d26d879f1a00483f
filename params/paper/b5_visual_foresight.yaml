# Paper preset: B.5 plans with Table 3's CEM and MBOLD's video model.
evaluation:
  eval_pairs: 5000
  n_gifs: 5
