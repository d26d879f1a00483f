# Smoke preset: the whole A.2 pipeline in seconds per task, for the tests.
tasks: [reach, push, door]
seeds: [0]
episodes: 40  # the a3 smoke dataset
n_goals: 4  # the a3 smoke test goals
video_width: 4
video_iterations: 4
video_eval_windows: 8
samples: 16
cem_iterations: 2
elites: 4
n_gifs: 1
