# cpu preset: the ablations on door sliding, where the paper reports CQL's effect, on half
# the test goals and every seed.
tasks: [door]
eval_goals: 50
evaluation:
  n_gifs: 1
