# cpu preset (the default): the whole study on a 2-core machine, every method shrunk alike;
# the 100 test goals, of which the planning notebooks plan for the first few.
tasks: [reach, push, door]
seeds: [0]
dataset: {episodes: 3000}  # mbold.data.CollectConfig: the a3 dataset every notebook reads
goals: {n_goals: 100}  # mbold.envs.testgoals.GoalConfig: the fixed test goals
eval_goals: 20  # the planning notebooks plan on the first eval_goals test goals (null: all)
