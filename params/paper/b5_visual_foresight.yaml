# Paper preset: B.5 plans with Table 3's CEM and MBOLD's video model.
evaluation:
  n_gifs: 5
