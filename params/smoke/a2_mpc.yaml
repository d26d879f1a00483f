# Smoke preset: the whole A.2 pipeline in seconds per task, for the tests.
video_model:
  width: 4
  iterations: 4
evaluation:
  video_eval_windows: 8
  ladder_goals: 1
  diagnostic_seeds: [0]
  replan_goals: 2
  ranking_starts: 1
  n_gifs: 1
planner:
  samples: 16
  iterations: 2
  elites: 4
