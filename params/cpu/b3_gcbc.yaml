# cpu preset: B.3's method, fewer updates.
method:
  iterations: 10000
