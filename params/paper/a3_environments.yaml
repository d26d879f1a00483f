# paper preset: the appendix's values (A.3, Table 2).
seeds: [0]
evaluation:
  workers: 0
  n_gifs: 5
