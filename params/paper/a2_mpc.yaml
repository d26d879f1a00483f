# Paper preset: Table 3 of the appendix (A.2) and the release's video model.
video_model:
  width: 32  # SAVP's default width (ngf = 32)
  cdna_kernels: 4
  iterations: 110000  # reference notes: about 110k-200k updates
  batch_size: 16  # reference notes
  lr: 0.001  # reference notes
evaluation:
  video_eval_windows: 256
  replan_ablation: true  # A.2: replanning every 6 against every 13 steps
  ladder_goals: 100  # the planning ladder (a diagnostic, not in the paper) on every goal
  ranking_starts: 32  # the model's ranking of CEM's samples against the simulator's (a diagnostic)
  n_gifs: 5
planner:
  samples: 200  # Table 3: samples per CEM iteration
  iterations: 3  # Table 3: CEM iterations
  elites: 10  # Table 3: elite fraction 0.05 of 200
  horizon: 13  # Table 3: planning horizon
  execute: 6  # Table 3: actions executed per planning step
  clip_to_episode: true
  executed: best  # the release executes the cheapest sample of the last iteration
  refit_std: false  # and resamples every iteration with the initial std
  elite_weights: exp  # around the elites' mean weighted by exp(-(cost - min cost))
  zero_first_action: true  # after a zero first action
