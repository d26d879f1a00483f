# cpu preset: Table 3's planner, MBOLD's cpu video model, the a2 notebook's 20 goals.
tasks: [reach, push, door]
seeds: [0]
episodes: 3000
n_goals: 100
eval_goals: 20
n_gifs: 3
