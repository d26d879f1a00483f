method: {iterations: 6, log_every: 2, checkpoint_every: 2, diagnostics_every: 6, diagnostics_pairs: 100}
evaluation: {eval_pairs: 100}
