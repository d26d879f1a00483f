# cpu preset: B.4's method and values, fewer updates and a smaller graph (paper: 93,750 updates, 2,000 frames).
tasks: [reach, push, door]
seeds: [0]
episodes: 3000
n_goals: 100
eval_goals: 20  # the planners' goals: each step scores 301 image pairs (0.75 ms each at one thread)
iterations: 3000
graph_size: 300  # 90,000 image pairs scored per graph
eval_pairs: 2000
n_gifs: 3
