# Paper preset: Table 3 of the appendix (A.2) and the release's video model.
tasks: [reach, push, door]
seeds: [0, 1, 2, 3, 4]
episodes: 10000  # A.3
n_goals: 100  # A.3
video_width: 32  # SAVP's default width (ngf = 32)
cdna_kernels: 4
video_iterations: 110000  # reference notes: about 110k-200k updates
video_batch_size: 16  # reference notes
video_lr: 0.001  # reference notes
video_eval_windows: 256
samples: 200  # Table 3: samples per CEM iteration
cem_iterations: 3  # Table 3: CEM iterations
elites: 10  # Table 3: elite fraction 0.05 of 200
horizon: 13  # Table 3: planning horizon
execute: 6  # Table 3: actions executed per planning step
replan_ablation: true  # A.2: replanning every 6 against every 13 steps
n_gifs: 5
device: auto
ladder_goals: 100  # the planning ladder (a diagnostic, not in the paper) on every goal
# where A.2 is silent: the planner's choices (README, "A.2"); the cost frame rule is the release's
cem_clip_to_episode: true
cem_executed: best  # the release executes the cheapest sample of the last iteration
cem_refit_std: false  # and resamples every iteration with the initial std
cem_elite_weights: exp  # around the elites' mean weighted by exp(-(cost - min cost))
cem_zero_first_action: true  # after a zero first action
