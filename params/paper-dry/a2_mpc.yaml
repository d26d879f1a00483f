video_model: {iterations: 6, log_every: 2, checkpoint_every: 2}
evaluation: {video_eval_windows: 16, ladder_goals: 1, ranking_starts: 1, n_gifs: 1}
