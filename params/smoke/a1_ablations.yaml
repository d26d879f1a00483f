# Smoke preset: seconds per task, for the tests.
tasks: [door]
seeds: [0]
episodes: 40
n_goals: 4
eval_pairs: 50
n_gifs: 1
