method: {iterations: 6, log_every: 2, checkpoint_every: 2}
evaluation: {curve_every: 2, curve_goals: 1, n_gifs: 1}
