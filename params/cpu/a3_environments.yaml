# cpu preset (the default): a whole study in a few hours on 2 cores.
tasks: [reach, push, door]
seeds: [0]
episodes: 3000  # of the paper's 10,000 per task
workers: 0  # one per core
n_goals: 100  # A.3: 100 fixed test goals per task
n_gifs: 3
