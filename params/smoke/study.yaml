# smoke preset: the study's pipeline end to end in minutes (CI): tiny datasets, a few updates.
tasks: [reach, push, door]
seeds: [0, 1]  # two, so that the tables' intervals and comparisons pool seeds; one-seed notebooks say so
dataset: {episodes: 40}  # mbold.data.CollectConfig: the a3 dataset every notebook reads
goals: {n_goals: 4}  # mbold.envs.testgoals.GoalConfig: the fixed test goals
eval_goals: null  # the planning notebooks plan on the first eval_goals test goals (null: all)
