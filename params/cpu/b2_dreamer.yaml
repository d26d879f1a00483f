# cpu preset: B.2's method and values on smaller batches and fewer updates (paper: 2,000 of 50 x 30).
tasks: [reach, push, door]
seeds: [0]
episodes: 3000
n_goals: 100
iterations: 200
batch_size: 16
batch_length: 30
imagine_starts: 128
log_every: 10
checkpoint_every: 50
curve_every: 50
curve_goals: 20
n_gifs: 3
