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
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, goals planned for, device
evaluation: dict | None = None  # validation pairs, GIFs (mbold.study.manifest.Evaluation)

# %%
import inspect

import matplotlib.pyplot as plt
import numpy as np

from mbold.distances import diagnostics
from mbold.envs import goal_distance
from mbold.planning.cem import pixel_cost
from mbold.study.session import Session

nb = Session("b5_visual_foresight", task, seed, preset, results_dir, record_path, study=study, evaluation=evaluation)
ds = nb.dataset

# %% [markdown]
# ## The cost
# B.5 scores an imagined sequence by the l2 distance between its final frame and
# the goal image, with pixels in [0, 1]; lower is closer:

# %%
print(inspect.getsource(pixel_cost))

# %% [markdown]
# ## How it orders states
# A.1's diagnostics of the pixel cost beside the Q-distance's (the a1 record) on
# the same validation pairs (a frame and a later frame of one trajectory), and each
# pair's pixel cost against the task's own distance between the two frames (Table
# 4's quantity: the hand, the boxes or the door), the one success is judged on. A
# cost that orders states as that distance does has a rank correlation near 1.

# %%
diag, diag_table = nb.diagnostics(pixel_cost, "pixel cost")
pairs = diagnostics.within_trajectory_pairs(ds, "val", nb.evaluation.eval_pairs, np.random.default_rng(seed))
now, later = (pairs["traj"], pairs["t"]), (pairs["traj"], pairs["goal_t"])
apart = goal_distance(task, ds.ee_pos[now], ds.obj_pos[now], ds.ee_pos[later], ds.obj_pos[later])
cost = pixel_cost(ds.images[now], ds.images[later])
against_task = diagnostics.rank_correlation(apart, cost)
fig, ax = plt.subplots(figsize=(5.5, 3.6))
ax.scatter(apart, cost, s=4, alpha=0.35)
ax.set(xlabel=f"{task}: distance between the frames on Table 4's quantity (m)", ylabel="pixel cost",
       title="pixel cost against the task's distance" + (f": Spearman {against_task:.2f}" if against_task is not None
                                                          else " (one of them constant)"))
fig.tight_layout()
nb.figs.save(fig, "pixel-cost")
diag_table

# %% [markdown]
# ## On the test goals
# The a2 notebook's video model and planner with the pixel cost, on the goals MBOLD
# planned for.

# %%
out, table = nb.beside_mbold(pixel_cost, "visual_foresight", "Visual Foresight")
table

# %% [markdown]
# ## Beside the paper
# The paper finds the pixel cost competitive on reaching, where the arm is most of
# what the image shows, and clearly behind MBOLD on pushing and door sliding,
# where the goal is about small objects that a pixel distance weighs little. The
# sentences below set this run beside MBOLD's on the same goals.

# %%
record = nb.close(**out, video_record=f"a2_mpc-{task}-s{seed}", diagnostics=diag,
                  pixel_cost_vs_task_distance=against_task,
                  inference_dtype=str(nb.mbold[1].inference_dtype).removeprefix("torch."))
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import findings
from mbold.study.manifest import A2, MAIN, PLANS, Notebook
from mbold.study.schema import PLANNED

STUDY = Notebook(
    reads=A2, shared=PLANS, evaluation=("eval_pairs", "n_gifs"), outcomes={"Visual Foresight": ("", MAIN)},
    diagnostics={"pixel cost (Visual Foresight)": "diagnostics"},
    record={**PLANNED, "video_record": str, "inference_dtype": str, "diagnostics": dict,
            "pixel_cost_vs_task_distance": (float, None)},
    said=findings.beside("Visual Foresight", ahead=lambda task: task != "reach", then=(
    " The same video model and planner: the Q-distance against the pixel distance.")))
