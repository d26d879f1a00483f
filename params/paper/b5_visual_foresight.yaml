# Paper preset: B.5 plans with Table 3's CEM and MBOLD's video model.
tasks: [reach, push, door]
seeds: [0, 1, 2, 3, 4]
episodes: 10000
n_goals: 100
n_gifs: 5
device: auto
