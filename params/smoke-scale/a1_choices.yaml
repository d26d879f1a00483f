# smoke-scale preset: two of the release's choices turned (reaching has no k-NN negatives), on
# the seed the smoke ladder ran.
seeds: [0]
choices:
  variants: [density_gap, rewards_0_1]
evaluation:
  eval_pairs: 50
