# cpu preset: Table 2's method, trained shorter.
method:
  iterations: 8000  # the validation Spearman stops rising well before (the records' diagnostics_curve)
  clip_target: true  # door sliding's critics diverged without it
  diagnostics_every: 1000
