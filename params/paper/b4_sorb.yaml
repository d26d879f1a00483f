# Paper preset: B.4 of the appendix.
tasks: [reach, push, door]
seeds: [0, 1, 2, 3, 4]
episodes: 10000  # A.3
n_goals: 100  # A.3
iterations: 93750  # B.4: 300 epochs, as MBOLD's distance
bins: 10  # B.4
graph_size: 2000  # B.4
maxdist: 4.0  # B.4
eval_pairs: 5000
n_gifs: 5
device: auto
