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
# # A.3 Environments: the three Sawyer tasks, their offline data and test goals
#
# MBOLD is evaluated on three simulated Sawyer tasks adapted from Meta-World:
# **reaching**, **object pushing** (three boxes) and **door sliding**. Every method
# learns from the same offline dataset of random-policy episodes (30 steps, actions
# smoothed with the filtered noise of Nagabandi et al. 2020, beta = 0.5, Table 4's
# standard deviations) and is tested on the same 100 fixed goals per task.
#
# This notebook shows one task: its camera, a random trajectory, how well the
# random data cover the workspace, the test goals, and two reference controllers
# run through the evaluation code that every method uses: one that does nothing
# and one that reads the true simulator state.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # the run's seed (the start state shown; the dataset's seed is the study's)
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset and test goals
evaluation: dict | None = None  # collection workers, GIFs per reference controller (mbold.study.manifest.Evaluation)

# %%
import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mbold.envs import SPECS, make
from mbold.evaluate import evaluate, summarise
from mbold.study.session import Session
from mbold.policies.scripted import NoOp, Scripted

nb = Session("a3_environments", task, seed, preset, results_dir, record_path, study=study, evaluation=evaluation)
figs = nb.figs
spec = SPECS[task]
env = make(task)
pd.DataFrame({"value": [spec.action_scale, spec.hand_low, spec.hand_high, spec.noise_std,
                        spec.compared, spec.threshold]},
             index=["action scale (m)", "hand box low", "hand box high",
                    "data-collection std (Table 4)", "compared in success", "threshold (m)"])

# %% [markdown]
# ## The camera
# One fixed oblique camera on the far side of the table looks back at the robot,
# 45 degrees down; observations are 64 x 64 RGB. Shown here: a random start.

# %%
obs, info = env.reset(seed=seed)
fig, ax = plt.subplots(figsize=(3, 3))
ax.imshow(obs)
ax.set_title(f"{task}: a start state (64x64)")
ax.axis("off")
figs.save(fig, "camera")

# %% [markdown]
# ## The offline dataset
# Random-policy episodes, collected in parallel and stored as memory-mapped arrays
# in the cache; a second run with the same parameters loads them.

# %%
t0 = time.perf_counter()
ds = nb.dataset
load_seconds = time.perf_counter() - t0
frames = ds.images.shape[0] * ds.images.shape[1]
fps = frames * ds.meta["collected_episodes"] / max(len(ds), 1) / ds.meta["collect_seconds"] \
    if ds.meta["collected_episodes"] else float("nan")
print(f"{len(ds)} episodes, images {ds.images.shape} {ds.images.dtype}; "
      f"collected at {fps:.0f} frames/s with {ds.meta['workers']} workers")
print({k: len(ds.split(k)) for k in ("train", "val", "test")}, "trajectories per split")

# %%
fig, axes = plt.subplots(1, 7, figsize=(14, 2.3))
for ax, t in zip(axes, range(0, 31, 5)):
    ax.imshow(ds.images[0, t])
    ax.set_title(f"t = {t}")
    ax.axis("off")
fig.suptitle(f"{task}: a random-policy trajectory")
figs.save(fig, "trajectory")

# %% [markdown]
# ## Workspace coverage
# The action scale was chosen so that 30-step random trajectories cover the hand's
# workspace (left). The middle panel shows how far the hand travels in one episode;
# the right one how far the task's objects move (nothing to move when reaching).

# %%
ee = np.asarray(ds.ee_pos)
fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
h = axes[0].hist2d(ee[..., 0].ravel(), ee[..., 1].ravel(), bins=30,
                   range=[[spec.hand_low[0] - 0.05, spec.hand_high[0] + 0.05],
                          [spec.hand_low[1] - 0.05, spec.hand_high[1] + 0.05]], cmap="viridis")
fig.colorbar(h[3], ax=axes[0])
axes[0].add_patch(plt.Rectangle(spec.hand_low[:2], spec.hand_high[0] - spec.hand_low[0],
                                spec.hand_high[1] - spec.hand_low[1], fill=False, color="w", ls="--"))
axes[0].set(title="hand xy, all frames", xlabel="x (m)", ylabel="y (m)")
travel = np.linalg.norm(ee[:, -1, :2] - ee[:, 0, :2], axis=-1)
axes[1].hist(travel, bins=30)
axes[1].set(title="hand xy displacement per episode", xlabel="m")
obj = np.asarray(ds.obj_pos)
if obj.shape[2]:
    moved = np.linalg.norm(obj[:, -1, :, :2] - obj[:, 0, :, :2], axis=-1)
    label = "box" if task == "push" else "door"
    axes[2].hist(moved.ravel(), bins=30, log=True)
    axes[2].set(title=f"{label} displacement per episode", xlabel="m")
else:
    moved = np.zeros((len(ds), 0))
    axes[2].axis("off")
fig.tight_layout()
figs.save(fig, "coverage")
coverage = {
    "hand_x_range": [float(ee[..., 0].min()), float(ee[..., 0].max())],
    "hand_y_range": [float(ee[..., 1].min()), float(ee[..., 1].max())],
    "hand_travel_median_m": float(np.median(travel)),
    "episodes_object_moved_1cm": float((moved > 0.01).any(-1).mean()) if moved.size else None,
}
coverage

# %% [markdown]
# ## Test goals
# Each goal is a start state and a goal image, rejection-sampled so that reaching
# it needs real motion (see `mbold.data.testgoals`). The same goals serve every
# method in the study.

# %%
goals = nb.goals
n_goals = nb.config("goals").n_goals
n_show = min(4, n_goals)
fig, axes = plt.subplots(2, n_show, figsize=(2.4 * n_show, 5), squeeze=False)
for i in range(n_show):
    axes[0, i].imshow(goals["start_image"][i]); axes[0, i].set_title(f"start {i}")
    axes[1, i].imshow(goals["goal_image"][i]); axes[1, i].set_title(f"goal {i}")
for ax in axes.ravel():
    ax.axis("off")
figs.save(fig, "goals")

if task == "reach":
    goal_motion = np.linalg.norm(goals["goal_ee_pos"][:, :2] - goals["start_ee_pos"][:, :2], axis=-1)
elif task == "push":
    goal_motion = np.linalg.norm(goals["goal_obj_pos"][..., :2] - goals["start_obj_pos"][..., :2], axis=-1).max(-1)
else:
    goal_motion = np.abs(goals["goal_obj_pos"][:, 0, 0] - goals["start_obj_pos"][:, 0, 0])
goal_stats = {"n_goals": int(n_goals), "random_episodes_tried": int(goals["tries"]),
              "acceptance_rate": float(n_goals / goals["tries"]),
              "required_motion_mean_m": float(goal_motion.mean()),
              "required_motion_min_m": float(goal_motion.min())}
goal_stats

# %% [markdown]
# ## Reference controllers
# Both run through `mbold.evaluate`, the code that evaluates every method. The
# no-op controller should almost never succeed: goals that need no motion would
# make every method look good. The scripted controller reads the true state; its
# success shows that the goals can be reached in 30 steps and that the success
# check recognises it.

# %%
outcomes = {}
for controller in (NoOp(), Scripted()):
    rows = evaluate(task, controller, goals, env=env, gifs=nb.evaluation.n_gifs, gif_dir=nb.gif_dir(f"-{controller.name}"),
                    resume=nb.progress(controller.name))
    outcomes[controller.name] = {**summarise(rows), "per_goal": rows}
table = pd.DataFrame({name: {"success rate": o["success_rate"], "mean final distance (m)": o["mean_final_distance"],
                             **({"success, every box within 5 cm": o["success_rate_every_box"]}
                                if "success_rate_every_box" in o else {})}
                      for name, o in outcomes.items()}).T
table

# %% [markdown]
# For pushing, success is the paper's criterion as its release computes it: the
# mean over the three boxes of the final xy distance to the goal within 0.05 m.
# The stricter criterion, every box within 0.05 m, is in the last column. The
# test goals move one box at least 0.15 m, so a controller that leaves the
# boxes where they are cannot meet the mean criterion.

# %%
fig, ax = plt.subplots(figsize=(5, 3))
top = max(r["distance"] for o in outcomes.values() for r in o["per_goal"])
bins = np.linspace(0.0, 1.05 * top + 1e-3, 21)
for name, o in outcomes.items():
    ax.hist([r["distance"] for r in o["per_goal"]], bins=bins, alpha=0.6, label=name)
ax.axvline(spec.threshold, color="k", ls="--", label="threshold")
ax.set(xlabel="final distance to goal (m)", ylabel="goals", title=f"{task}: reference controllers")
ax.legend()
figs.save(fig, "reference")

# %% [markdown]
# The run's deterministic facts, rounded: the same preset and seed give the same
# values (the tests compare them with a stored run of the smoke preset).

# %%
# NBVAL_CHECK_OUTPUT
print({"episodes": len(ds), "images": list(ds.images.shape), "splits": {k: len(ds.split(k)) for k in ("train", "val", "test")},
       "first_actions": np.round(np.asarray(ds.actions[0, :2]), 3).tolist(),
       "mean_pixel_episode_0": round(float(np.asarray(ds.images[0]).mean()), 2), "test_goal_tries": int(goals["tries"]),
       **{f"{name}_success": round(o["success_rate"], 3) for name, o in outcomes.items()},
       **{f"{name}_distance": round(o["mean_final_distance"], 3) for name, o in outcomes.items()}})

# %%
nb.close(dataset={"episodes": len(ds), "frames": int(frames), "collect_fps": fps, "collect_workers": ds.meta["workers"],
                 "splits": {k: len(ds.split(k)) for k in ("train", "val", "test")}},
         coverage=coverage, test_goals=goal_stats, controllers={name: dict(o) for name, o in outcomes.items()})
env.close()

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.study.manifest import REFERENCE, Notebook

STUDY = Notebook(
    reads=(), evaluation=("workers", "n_gifs"), shared=("dataset", "goals"), device=False,
    outcomes={"no-op": ("controllers.noop", REFERENCE), "scripted (true state)": ("controllers.scripted", REFERENCE)},
    record={"controllers": dict, "coverage": dict, "dataset": dict, "test_goals": dict})
