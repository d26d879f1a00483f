# cpu preset: Table 2's method and values, scaled to about 15 minutes per task on 2 cores.
tasks: [reach, push, door]
seeds: [0]
episodes: 3000  # the cpu a3 dataset (paper: 10,000)
iterations: 10000  # of the paper's 93,750 (about 8 epochs of the 81,000 train transitions)
batch_size: 64  # Table 2: 32 future + 32 negative goals
knn_frames: 200000  # A.1 (the index holds all 83,700 train frames)
log_every: 50
checkpoint_every: 1000
eval_pairs: 2000
diagnostics_every: 1000
diagnostics_pairs: 500
