# Paper preset: B.4 of the appendix.
method:
  iterations: 93750  # B.4: 300 epochs, as MBOLD's distance
  bins: 10  # B.4
  graph_size: 2000  # B.4
  maxdist: 4.0  # B.4
evaluation:
  eval_pairs: 5000
  n_gifs: 5
