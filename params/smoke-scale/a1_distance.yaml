# smoke-scale preset: twice the smoke preset's updates, the distance kept at the smoke preset's count.
method:
  iterations: 12
  keep_at: [6]
  diagnostics_every: 6
