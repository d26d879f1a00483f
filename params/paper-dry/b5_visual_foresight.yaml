evaluation: {eval_pairs: 100, n_gifs: 1}
