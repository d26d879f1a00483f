method: {iterations: 6, log_every: 2, checkpoint_every: 2}
evaluation: {eval_pairs: 100, n_gifs: 1}
