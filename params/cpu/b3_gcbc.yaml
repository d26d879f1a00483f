# cpu preset: B.3's method and values, fewer updates (paper: 3,125,000).
tasks: [reach, push, door]
seeds: [0]
episodes: 3000  # the cpu a3 dataset
n_goals: 100
iterations: 10000
log_every: 50
checkpoint_every: 1000
eval_pairs: 2000
n_gifs: 3
