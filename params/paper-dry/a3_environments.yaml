evaluation: {n_gifs: 1}
