# paper preset: the appendix's values (A.3): 10,000 episodes and 100 test goals per task, five
# training seeds; every notebook plans on all 100 goals.
tasks: [reach, push, door]
seeds: [0, 1, 2, 3, 4]
dataset: {episodes: 10000}  # mbold.data.CollectConfig: the a3 dataset every notebook reads
goals: {n_goals: 100, seed: 2021}  # mbold.envs.testgoals.GoalConfig: the fixed test goals
eval_goals: null  # the planning notebooks plan on the first eval_goals test goals (null: all)
device: auto  # CUDA when available
