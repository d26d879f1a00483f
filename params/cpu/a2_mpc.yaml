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
video_iterations: 3000
sampling_k: 270.0  # own predictions replace the true frames around update 1,500
video_eval_windows: 128
n_gifs: 3
ladder_goals: 20  # the planning ladder on the same 20 goals
