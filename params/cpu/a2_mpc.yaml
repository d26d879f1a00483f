# cpu preset: Table 3's planner with a small video model (no CDNA kernels: the flow-warped
# previous frame and the first context frame are its candidates).
video_model:
  width: 8
  cdna_kernels: 0
  iterations: 4500  # fewer, and the video model loses reaching's goals (the ladder)
  sampling_k: 380.0  # own predictions replace the true frames halfway through training
