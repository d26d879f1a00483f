# cpu preset: Table 3's planner with a small video model (no CDNA kernels: the flow-warped
# previous frame and the first context frame are its candidates), planned on the first 20
# of the 100 test goals.
tasks: [reach, push, door]
seeds: [0]
episodes: 3000  # the cpu a3 dataset
n_goals: 100
eval_goals: 20
video_width: 8
cdna_kernels: 0
video_iterations: 4500  # the ladder: the video model loses most of reaching's goals (3,000 updates: 0.40 against 1.00 with the simulator)
sampling_k: 380.0  # own predictions replace the true frames around update 2,250
video_eval_windows: 128
n_gifs: 3
ladder_goals: 20  # the planning ladder on the same 20 goals
