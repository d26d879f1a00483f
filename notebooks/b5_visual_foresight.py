# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # B.5 Visual Foresight: the same planner with a pixel cost
#
# Visual Foresight (Finn & Levine 2017; Ebert et al. 2018) plans exactly as MBOLD
# does, with the same video model, CEM and test goals, but scores an imagined
# sequence by the l2 distance between its final frame and the goal image. Any
# difference from MBOLD is the cost's.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # the planner's seed
preset = "smoke"
results_dir = "results/smoke"
record_path = ""  # where the runner wants the record; empty when run by hand
episodes = 20  # dataset episodes, as in the a3 notebook (paper: 10,000)
dataset_seed = 0  # the dataset's seed
n_goals = 5  # test goals, as in the a3 notebook (paper: 100)
eval_goals: int | None = None  # plan on the first eval_goals of them only (None: all), as in a2
goal_seed = 2021  # seed of the test goals
n_gifs = 2  # episode GIFs
device = "auto"  # auto: CUDA when available

# %%
import pandas as pd

from mbold import results, tables, video
from mbold.data import CollectConfig, collect
from mbold.envs import make
from mbold.envs.testgoals import GoalConfig, load_or_make
from mbold.evaluate import summarise
from mbold.planning import CEMConfig, pixel_cost, run_on_goals

ds = collect(CollectConfig(task=task, episodes=episodes, seed=dataset_seed))
goals = load_or_make(GoalConfig(task=task, n_goals=n_goals, seed=goal_seed))
a2 = results.read_record(results_dir, "a2_mpc", task, seed)  # the video model MBOLD planned with
vid, _ = video.fit(ds, video.VideoConfig(**a2["video"]["config"]), seed=a2["video"]["seed"], device=device)

# %%
env = make(task)
cfg = CEMConfig(**a2["planner"])  # the planner MBOLD used (a2)
out = run_on_goals(task, vid.imagine, pixel_cost, goals, cfg, seed=seed, name="visual_foresight", env=env,
                   limit=eval_goals, gifs=n_gifs, gif_dir=f"{results_dir}/gifs/b5_visual_foresight-{task}-s{seed}")
vf = summarise(out["per_goal"])
mbold = summarise(tables.mbold_run(a2)["per_goal"][:vf["n_goals"]])  # the same goals
verdict = tables.beside_mbold("Visual Foresight", task, vf, mbold, paper_has_mbold_ahead=task != "reach")
print(verdict + " The same video model and planner: the Q-distance against the pixel distance.")
pd.DataFrame({"visual foresight": vf, "mbold (a2, same goals)": mbold}).T

# %% [markdown]
# ## Beside the paper
# The paper finds the pixel cost competitive on reaching, where the arm is most of
# what the image shows, and clearly behind MBOLD on pushing and door sliding,
# where the goal is about small objects that a pixel distance weighs little.

# %%
if record_path:
    results.write_record(record_path, **out, video_record=f"a2_mpc-{task}-s{seed}",
                         inference_dtype=str(vid.inference_dtype).removeprefix("torch."), summary=verdict)
env.close()
