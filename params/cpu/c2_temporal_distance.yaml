# cpu preset: C.2's model and values, fewer updates (paper: 3,125,000); the a2 notebook's 20 goals.
tasks: [reach, push, door]
seeds: [0]
episodes: 3000
n_goals: 100
eval_goals: 20
iterations: 10000
log_every: 50
checkpoint_every: 1000
eval_pairs: 2000
n_gifs: 3
