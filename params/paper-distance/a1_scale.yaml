# paper-distance preset: the distance at the appendix's scale planned with the cpu preset's video
# model and planner on its 100 test goals, every seed; rung (ii) with the distances kept at
# 8,000, 25,000 and 50,000 updates on seed 0 alone.
evaluation:
  diagnostic_seeds: [0]
