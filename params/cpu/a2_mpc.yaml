# cpu preset: Table 3's planner with a small video model.
tasks: [reach, push, door]
seeds: [0]
episodes: 3000  # the cpu a3 dataset
n_goals: 100
video_width: 8
video_iterations: 6000
video_eval_windows: 128
n_gifs: 3
oracle_goals: 20  # goals also planned with the true simulator (a diagnostic)
