# cpu preset: Table 3's planner with a small video model (no CDNA kernels: the flow-warped
# previous frame and the first context frame are its candidates).
video_model:
  width: 8
  cdna_kernels: 0
  iterations: 4500  # fewer, and the video model loses reaching's goals (the ladder)
  sampling_k: 380.0  # own predictions replace the true frames halfway through training
evaluation:
  ladder_goals: 100  # every rung on every test goal
  diagnostic_seeds: [0]  # the ranking, the replanning ablation and the ladder on seed 0 only
  replan_goals: 20  # the replanning ablation (A.2) on the first 20 goals
