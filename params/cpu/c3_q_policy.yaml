# cpu preset: C.3 on the a1 record's Q-learning, with 3,000 updates (MBOLD's distance: 8,000).
tasks: [reach, push, door]
seeds: [0]
episodes: 3000
n_goals: 100
iterations: 3000
eval_pairs: 2000
n_gifs: 3
