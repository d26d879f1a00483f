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
# # A.1 The dynamical distance: offline goal-conditioned Q-learning on images
#
# MBOLD's cost is a Q-function learned only from the random-policy data: twin
# critics and an actor (TD3) on pairs of 64 x 64 images, goals relabeled from the
# same trajectory's future or taken from other trajectories where the arm was in a
# similar pose (k-NN in joint space), and Lagrangian CQL to keep the Q of actions
# the data do not support low. With rewards 1 per step and 10 on reaching the goal
# and gamma = 0.8, Q = 5 + 5 * 0.8^(k - 1) for a goal k steps away: higher is
# closer, and Q converts to a distance in steps.
#
# This notebook trains the distance for one task and seed and checks, on
# validation trajectories it never saw, that it orders states by how many steps
# separate them from the goal.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed (the dataset is the study's)
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): the dataset, the device
method: dict | None = None  # the Q-distance (mbold.distances.qfunction.QConfig: Table 2)
evaluation: dict | None = None  # validation pairs of the diagnostics (mbold.study.manifest.Evaluation)

# %%
import time
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mbold.learning import train
from mbold.distances import diagnostics, qfunction
from mbold.data.goals import GoalSampler, batch_arrays
from mbold.study.session import Session

nb = Session("a1_distance", task, seed, preset, results_dir, record_path, study=study, method=method, evaluation=evaluation)
figs, ds, cfg = nb.figs, nb.dataset, nb.config("method")
p, iterations, eval_pairs = cfg.p, cfg.iterations, nb.evaluation.eval_pairs
pd.Series({**asdict(cfg), "cql_tau": cfg.tau(task), "negative_goals": cfg.negatives(task)}, name="value").to_frame()

# %% [markdown]
# ## The goals it learns from
# Top row: a state and a future goal of its own trajectory. Bottom row: the same
# state with a negative goal, the frame of another trajectory whose arm pose is
# nearest to the future goal's: the arm agrees, the objects do not. (Whether the
# learner is trained with negatives is `negative_goals`, by default per task as in
# the release, which trains reaching without them: in a scene with nothing but the
# arm, a frame with the goal's arm pose is the goal.)

# %%
sampler = GoalSampler(ds, "train", p=p, knn_frames=cfg.knn_frames, seed=seed)
rng = np.random.default_rng(seed)
n_show = 4
fut = sampler.future(rng, n_show)
neg = sampler.negative_of(fut, rng)
fig, axes = plt.subplots(2, 2 * n_show, figsize=(2 * 2 * n_show, 4.4))
for row, s in enumerate((fut, neg)):
    b = batch_arrays(ds, s)
    for i in range(n_show):
        axes[row, 2 * i].imshow(b["obs"][i]); axes[row, 2 * i].set_title(f"state t={s['t'][i]}", fontsize=8)
        label = "future" if row == 0 else "negative"
        axes[row, 2 * i + 1].imshow(b["goal"][i])
        axes[row, 2 * i + 1].set_title(f"{label} goal (traj {s['goal_traj'][i]}, t={s['goal_t'][i]})", fontsize=8)
for ax in axes.ravel():
    ax.axis("off")
figs.save(fig, "goal-examples")
gaps = sampler.future(rng, 20_000)
print(f"future goals: P(reached on this step) = {gaps['reached'].mean():.3f} (p = {p}); "
      f"mean gap {np.mean(gaps['goal_t'] - gaps['t']):.2f} steps; k-NN index over {len(sampler.index)} frames")

# %% [markdown]
# ## Training
# Progress, a CSV log and checkpoints live in the cache; an interrupted run resumes
# from its last checkpoint, and a finished one is loaded.

# %%
t0 = time.perf_counter()
learner, log = qfunction.fit(task, ds, cfg, seed=seed)
fit_seconds = time.perf_counter() - t0
train_seconds = float(log["seconds"].iloc[-1])
ms_per_update = 1000 * train_seconds / iterations
print(f"{iterations} updates in {train_seconds:.0f} s ({ms_per_update:.0f} ms per update) on {learner.device}")

# %%
cols = [("critic/bellman", "Bellman error (sum of both critics)"), ("critic/q1", "Q1 at dataset actions"),
        ("cql/q_random", "Q at random actions"), ("actor/loss", "actor loss (-Q1)")]
fig, axes = plt.subplots(1, 4, figsize=(16, 3))
for ax, (col, title) in zip(axes, cols):
    if col in log:
        ax.plot(log["update"], log[col])
    ax.set(title=title, xlabel="update")
fig.tight_layout()
figs.save(fig, "training")
along = log[log["diag/spearman"].notna()] if "diag/spearman" in log else log.iloc[:0]
if len(along):  # A.1's diagnostics on validation pairs along training
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(along["update"], along["diag/spearman"], "o-", label="Spearman vs steps")
    ax.plot(along["update"], along["diag/auc"], "s-", label="AUC future vs negatives")
    ax.set(xlabel="update", title="validation diagnostics along training", ylim=(0, 1)); ax.legend()
    fig.tight_layout()
    figs.save(fig, "diagnostics-along-training")
if cfg.cql:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3))
    axes[0].plot(log["update"], log["cql/alpha"]); axes[0].set(title="CQL alpha", xlabel="update", yscale="log")
    axes[1].plot(log["update"], log["cql/gap1"], label="critic 1")
    axes[1].plot(log["update"], log["cql/gap2"], label="critic 2")
    axes[1].axhline(learner.tau, color="k", ls="--", label="slack tau")
    axes[1].set(title="CQL gap", xlabel="update"); axes[1].legend()
    fig.tight_layout()
    figs.save(fig, "cql")

# %% [markdown]
# ## Does it measure steps?
# On validation trajectories: pairs (state, goal) of the same trajectory, 1 to 30
# steps apart. The Spearman correlation between the predicted distance and the
# true number of steps says whether the order is right (1: perfectly monotone).
# A random trajectory wanders and comes back, so the steps it took overstate the
# true distance; for scale, the same correlation for the task's own distance
# between the two frames (hand, box or door) and for the hand's distance is
# printed beside: what a geometric distance scores on the same pairs. Then the AUC of
# telling future goals from negative goals: a distance that only looked at the arm
# would score 0.5 (for reaching, where the arm is all there is, 0.5 is right).

# %%
cost = lambda obs, goal: learner.cost(obs, goal).cpu().numpy()  # -Q: same order as the distance
pairs = diagnostics.spearman_vs_steps(cost, ds, "val", n=eval_pairs, seed=seed)
sep = diagnostics.future_vs_negative_auc(cost, ds, "val", n=eval_pairs, p=p, seed=seed)
g = learner.cfg
pred_steps = qfunction.steps(-pairs["predicted"], g.gamma, g.r_step, g.r_goal)
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
per = pd.DataFrame({"true": pairs["true_steps"], "pred": np.minimum(pred_steps, 40)}).groupby("true")["pred"]
axes[0].scatter(pairs["true_steps"], np.minimum(pred_steps, 40), s=4, alpha=0.3)
axes[0].plot(per.median().index, per.median().values, "r-", label="median")
axes[0].plot([1, 30], [1, 30], "k--", lw=1, label="ideal")
axes[0].set(xlabel="true steps to goal", ylabel="predicted steps (capped at 40)",
            title=f"{task}: Spearman {pairs['spearman']:.2f}")
axes[0].legend()
q_future, q_negative = -sep["future"], -sep["negative"]
bins = np.linspace(min(q_future.min(), q_negative.min()), max(q_future.max(), q_negative.max()) + 1e-6, 30)
axes[1].hist(q_future, bins=bins, alpha=0.6, label="future goals")
axes[1].hist(q_negative, bins=bins, alpha=0.6, label="negative goals")
axes[1].set(xlabel="Q (higher is closer)", title=f"future vs negative: AUC {sep['auc']:.2f}")
axes[1].legend()
fig.tight_layout()
figs.save(fig, "diagnostics")
at_1 = pred_steps[pairs["true_steps"] == 1]
median_at_1 = float(np.median(at_1)) if len(at_1) else float("inf")
diag = {"spearman": pairs["spearman"], "auc_future_vs_negative": sep["auc"],
        "spearman_task_distance": pairs["spearman_task_distance"],
        "spearman_hand_distance": pairs["spearman_hand_distance"],
        # None where no pair is one step apart or the median such pair is "never" (Q <= Q_far)
        "median_predicted_steps_at_1": median_at_1 if np.isfinite(median_at_1) else None}
diag

# %% [markdown]
# ## The distance over the workspace
# For one goal image (a validation frame), the predicted distance of every
# validation frame, averaged over the frames whose hand lies in each cell of a grid
# over the table. For reaching it should form a basin around the goal's hand
# position (the star).

# %%
val = ds.split("val")
frames = np.asarray(ds.images[val]).reshape(-1, 64, 64, 3)
hand = np.asarray(ds.ee_pos[val]).reshape(-1, 3)
goal_index = int(np.argmin(np.linalg.norm(hand[:, :2] - hand[:, :2].mean(0), axis=1)))
d = qfunction.steps(learner.q_value(frames, frames[goal_index]).cpu().numpy(), g.gamma, g.r_step, g.r_goal)
d = np.minimum(d, 40)
edges = (np.linspace(hand[:, 0].min(), hand[:, 0].max(), 16), np.linspace(hand[:, 1].min(), hand[:, 1].max(), 16))
total, _, _ = np.histogram2d(hand[:, 0], hand[:, 1], bins=edges, weights=d)
count, _, _ = np.histogram2d(hand[:, 0], hand[:, 1], bins=edges)
fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
axes[0].imshow(frames[goal_index]); axes[0].set_title("goal image"); axes[0].axis("off")
im = axes[1].imshow(np.where(count > 0, total / np.maximum(count, 1), np.nan).T, origin="lower",
                    extent=(edges[0][0], edges[0][-1], edges[1][0], edges[1][-1]), aspect="auto", cmap="viridis_r")
axes[1].plot(*hand[goal_index, :2], "r*", ms=14)
axes[1].set(xlabel="hand x (m)", ylabel="hand y (m)", title="mean predicted steps to the goal")
fig.colorbar(im, ax=axes[1])
fig.tight_layout()
figs.save(fig, "workspace")
near = np.linalg.norm(hand[:, :2] - hand[goal_index, :2], axis=1)
basin = {"spearman_with_hand_distance_to_goal": diagnostics.rank_correlation(near, d)}  # None: d is constant
basin

# %% [markdown]
# ## Beside the paper
# The paper reports no direct measure of its distance; what A.1 states is that CQL
# changes door sliding's planning success (41% without, 58% with) and that the
# (1, 10) and (0, 1) rewards give results within one standard deviation. Those are
# planning outcomes, checked in the A.2 notebook and the ablations. Here we check
# what they rest on: a distance that is monotone in the true number of steps
# (Spearman above) and that does not mistake another trajectory's frame with the
# same arm pose for a nearby goal (AUC above).

# %% [markdown]
# The run's deterministic facts, rounded (compared with a stored smoke run in the tests).

# %%
# NBVAL_CHECK_OUTPUT
print({"updates": int(log["update"].iloc[-1]), "bellman": round(float(log["critic/bellman"].iloc[-1]), 2),
       "spearman": round(float(diag["spearman"]), 2), "auc": round(float(diag["auc_future_vs_negative"]), 2)})

# %%
nb.close(config=asdict(cfg), tau=learner.tau, device=str(learner.device), iterations=iterations,
         train_seconds=train_seconds, fit_seconds=fit_seconds, ms_per_update=ms_per_update,
         final_log={k: float(v) for k, v in log.iloc[-1].to_dict().items()},
         learning_curve=train.curve(log, "critic/bellman"),
         diagnostics_curve={m: train.curve(log, f"diag/{m}") for m in ("spearman", "auc")} if len(along) else None,
         diagnostics=diag, workspace=basin,
         dataset={"episodes": len(ds), "train": len(ds.split("train")), "val": len(val)})

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.study.manifest import Notebook
from mbold.study.schema import DISTANCE, NUMBER

STUDY = Notebook(
    settings={"method": "mbold.distances.qfunction:QConfig"}, evaluation=("eval_pairs",), shared=("dataset", "device"),
    curves={"MBOLD Q-distance": "learning_curve", "MBOLD Q-distance, validation": "diagnostics_curve.spearman"},
    diagnostics={"MBOLD Q-distance": "diagnostics"},
    record={**DISTANCE, "tau": NUMBER, "device": str, "iterations": int, "fit_seconds": NUMBER, "ms_per_update": NUMBER,
            "final_log": dict, "diagnostics_curve": (dict, None), "workspace": dict, "dataset": dict})
