# cpu preset: C.1's model, fewer updates.
method:
  iterations: 6000
