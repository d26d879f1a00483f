# cpu preset: C.3 on the a1 record's Q-learning, fewer updates.
method:
  iterations: 3000
