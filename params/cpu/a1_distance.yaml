# cpu preset: Table 2's method and values, 8,000 updates (about 17 minutes per task at one thread).
tasks: [reach, push, door]
seeds: [0]
episodes: 3000  # the cpu a3 dataset (paper: 10,000)
iterations: 8000  # of the paper's 93,750 (about 6 epochs of the 81,000 train transitions): over 15,000 updates the validation
  # Spearman was flat from 6,000 on (reach 0.57 at 6,000 and 0.57 at 15,000, push 0.47 from 3,000 to 9,000, 0.49 at 15,000)
batch_size: 64  # Table 2: 32 future + 32 negative goals (64 future goals where a task has no negatives)
knn_frames: 200000  # A.1 (the index holds all 83,700 train frames)
log_every: 50
checkpoint_every: 1000
eval_pairs: 2000
diagnostics_every: 1000
diagnostics_pairs: 500
clip_target: true  # door sliding's critics diverged without it (Q -116 at 15,000 updates, README A.1)
