# Paper preset: C.3 of the appendix; the rest of the Q-learning is the a1 record's (Table 2).
tasks: [reach, push, door]
seeds: [0, 1, 2, 3, 4]
episodes: 10000  # A.3
n_goals: 100  # A.3
shooting_actions: 100  # C.3
eval_pairs: 5000
n_gifs: 5
device: auto
