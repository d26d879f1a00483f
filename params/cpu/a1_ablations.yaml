# cpu preset: the ablations on door sliding, where the paper reports CQL's effect.
tasks: [door]
evaluation:
  n_gifs: 1
