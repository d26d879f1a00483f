# paper-distance preset: the release's choices turned one at a time (mbold.distances.choices)
# at the cpu preset's scale, on its data and seed 0 (the seed its a2 ladder ran), each planned
# with the true simulator on the ladder's 100 goals.
seeds: [0]
choices:
  variants: [no_knn_negatives, density_gap, rewards_0_1]
