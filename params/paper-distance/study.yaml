# paper-distance preset: the cpu preset (params/cpu/) with the appendix's scale for the
# distance alone: A.3's 10,000 episodes per task and Table 2's 93,750 updates (300 epochs),
# every other A.1 setting the cpu preset's (its clip_target included). It runs the notebooks
# named below for pushing and door sliding; its distances are planned (a1_scale) with the cpu preset's
# own video model and planner on the same test goals, so that the two scales differ by the
# distance alone (issue: is the gap to the paper the preset's cut or the method?).
base: cpu
notebooks: [a1_distance, a1_scale, a1_choices, tables]
tasks: [push, door]
seeds: [0, 1, 2]
dataset: {episodes: 10000}  # A.3
