# cpu preset: Table 3's planner, MBOLD's cpu video model.
tasks: [reach, push, door]
seeds: [0]
episodes: 3000
n_goals: 100
n_gifs: 3
