# cpu preset: C.2's model, fewer updates.
method:
  iterations: 10000
