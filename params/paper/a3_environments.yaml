# paper preset: the appendix's values (A.3, Table 2).
tasks: [reach, push, door]
seeds: [0]
episodes: 10000  # A.3 / Table 2: 10,000 trajectories of 30 steps per task
workers: 0
n_goals: 100  # A.3: 100 test goals per task
n_gifs: 5
