# paper-dry preset: the paper preset (params/paper/) at the appendix's model and batch sizes,
# with its long counts cut: a few updates per learner, a few episodes, one goal. It tells
# whether every notebook runs at the paper's sizes, what each learner costs per update and
# per plan, and how long the paper preset would take (the tables' projection). Every setting
# not named here or in this folder's other files is the paper preset's.
base: paper
seeds: [0]
dataset: {episodes: 40}
goals: {n_goals: 2}
eval_goals: 1
