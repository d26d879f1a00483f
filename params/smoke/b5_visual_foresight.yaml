# Smoke preset: seconds per task, for the tests.
tasks: [reach, push, door]
seeds: [0]
episodes: 40
n_goals: 4
n_gifs: 1
