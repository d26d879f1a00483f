# cpu preset: the ablations on door sliding, where the paper reports CQL's effect; the a2
# notebook's 20 goals.
tasks: [door]
seeds: [0]
episodes: 3000
n_goals: 100
eval_goals: 20
variants: [no_cql, rewards_0_1]
eval_pairs: 2000
n_gifs: 1
