# cpu preset (the default): the whole study on a 2-core machine, every method shrunk alike;
# every planner and policy of the main table on all 100 test goals and three seeds (the
# ablations on fewer goals or one seed: their own files say which).
tasks: [reach, push, door]
seeds: [0, 1, 2]  # the learners' and planners' seeds; the dataset, the test goals and a2's video model are shared
dataset: {episodes: 3000}  # mbold.data.CollectConfig: the a3 dataset every notebook reads
goals: {n_goals: 100}  # mbold.envs.testgoals.GoalConfig: the fixed test goals
eval_goals: null  # the planning notebooks plan on the first eval_goals test goals (null: all)
