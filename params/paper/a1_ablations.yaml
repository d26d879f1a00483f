# Paper preset: A.1's ablations (CQL off; rewards (0, 1)), planned with Table 3's CEM.
tasks: [reach, push, door]
seeds: [0, 1, 2, 3, 4]
episodes: 10000  # A.3
n_goals: 100  # A.3
variants: [no_cql, rewards_0_1]
eval_pairs: 5000
n_gifs: 5
device: auto
