# Paper preset: C.3 of the appendix; the rest of the Q-learning is the a1 record's (Table 2).
method:
  shooting_actions: 100  # C.3
evaluation:
  eval_pairs: 5000
  n_gifs: 5
