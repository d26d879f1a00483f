# Smoke preset: the whole B.4 pipeline in seconds per task, for the tests.
tasks: [reach, push, door]
seeds: [0]
episodes: 40
n_goals: 4
iterations: 6
graph_size: 20
eval_pairs: 100
n_gifs: 1
