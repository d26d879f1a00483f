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
# # C.2 Temporal distance regression
#
# The ablation of MBOLD's distance with a supervised one: regress the number of
# steps between two frames of a trajectory, capped at 10, and plan with it. It
# sees the same trajectories as the Q-distance but learns how many steps the
# random policy took, not how few an optimal one would need, and it never sees a
# frame of another trajectory as a goal. Same video model, planner and test goals
# as MBOLD (A.2); only the cost changes.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed, and the seed of the MBOLD run compared with
preset = "smoke"
results_dir = "results/smoke"
record_path = ""  # where the runner wants the record; empty when run by hand
episodes = 20  # dataset episodes, as in the a3 notebook (paper: 10,000)
dataset_seed = 0  # the dataset's seed
n_goals = 5  # test goals, as in the a3 notebook (paper: 100)
eval_goals: int | None = None  # plan on the first eval_goals of them only (None: all), as in a2
goal_seed = 2021  # seed of the test goals
maxdist = 10  # C.2: labels min(t_g - t_i, maxdist)
iterations = 20  # updates (C.2: 3,125,000, 1,000 epochs)
batch_size = 32  # C.2
lr = 3e-4  # C.2: the Q-distance's optimiser and learning rate
log_every = 5  # updates per row of the training log
checkpoint_every = 10  # updates per checkpoint
eval_pairs = 200  # validation pairs for the Spearman and AUC diagnostics
p = 0.3  # future-goal parameter of the AUC's positives (as A.1)
n_gifs = 2  # episode GIFs
device = "auto"  # auto: CUDA when available

# %%
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mbold import results, tables, train, video
from mbold.data import CollectConfig, collect
from mbold.distances import diagnostics, temporal
from mbold.envs.testgoals import GoalConfig, load_or_make
from mbold.evaluate import summarise
from mbold.planning import CEMConfig, run_on_goals

figs = results.Figures(results_dir, f"c2_temporal_distance-{task}-s{seed}")
ds = collect(CollectConfig(task=task, episodes=episodes, seed=dataset_seed))
goals = load_or_make(GoalConfig(task=task, n_goals=n_goals, seed=goal_seed))
cfg = temporal.TemporalConfig(maxdist=maxdist, lr=lr, batch_size=batch_size, iterations=iterations,
                              log_every=log_every, checkpoint_every=checkpoint_every)
model, log = temporal.fit(ds, cfg, seed=seed, device=device)
train_seconds = float(log["seconds"].iloc[-1])
print(f"{iterations} updates in {train_seconds:.0f} s on {model.device}")

# %% [markdown]
# ## Training, and what it predicts
# The regression loss, then the predicted distance of validation pairs against
# their true number of steps: it should rise with the steps and flatten at the cap.

# %%
pairs = diagnostics.spearman_vs_steps(model.distance, ds, "val", n=eval_pairs, seed=seed)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
axes[0].plot(log["update"], log["temporal/mse"]); axes[0].set(title="l2 loss", xlabel="update", yscale="log")
axes[1].scatter(pairs["true_steps"], pairs["predicted"], s=4, alpha=0.3)
axes[1].plot([1, 30], np.minimum([1, 30], maxdist), "k--", lw=1, label="min(steps, maxdist)")
axes[1].set(xlabel="true steps", ylabel="predicted distance", title=f"Spearman {pairs['spearman']:.2f}")
axes[1].legend()
fig.tight_layout()
figs.save(fig, "training")

# %% [markdown]
# ## Diagnostics beside the Q-distance's
# Spearman correlation with the true steps and the AUC of future against negative
# goals (A.1's diagnostics, the same validation pairs as the a1 notebook's).

# %%
diag = diagnostics.summary(model.distance, ds, "val", n=eval_pairs, p=p, seed=seed)
a1 = results.read_record(results_dir, "a1_distance", task, seed)
pd.DataFrame({"temporal regression": diag, "mbold Q-distance (a1)": {k: a1["diagnostics"][k] for k in diag}}).T

# %% [markdown]
# ## Planning with it
# MBOLD's video model and CEM, the regressed distance of the final imagined frame
# to the goal as the cost.

# %%
a2 = results.read_record(results_dir, "a2_mpc", task, seed)
vid = video.from_record(ds, a2, device=device)
cem_cfg = CEMConfig(**a2["planner"])  # the planner MBOLD used (a2)
out = run_on_goals(task, vid.imagine, model.cost, goals, cem_cfg, seed=seed, name="temporal_distance",
                   limit=eval_goals, gifs=n_gifs, gif_dir=f"{results_dir}/gifs/c2_temporal_distance-{task}-s{seed}")
mbold = summarise(tables.mbold_run(a2)["per_goal"][:out["n_goals"]])
ours = summarise(out["per_goal"])
verdict = tables.beside_mbold("the temporal regression", task, ours, mbold, diag, a1["diagnostics"])
print(verdict)
pd.DataFrame({"temporal distance": ours, "mbold (a2, same goals)": mbold}).T

# %% [markdown]
# ## Beside the paper
# The appendix gives C.2's settings, not its outcome; the paper's comparison of
# costs (in its main text) has this distance behind MBOLD's. Reasons to expect it:
# the random policy's step counts overstate how far states are, and without
# negative goals the regression can ignore the objects when the arm pose agrees.
# The sentence above sets ours beside that.

# %%
if record_path:
    results.write_record(record_path, **out,
                         config=asdict(cfg), train_seconds=train_seconds, diagnostics=diag,
                         learning_curve=train.curve(log, "temporal/mse"),
                         video_record=f"a2_mpc-{task}-s{seed}", figures=figs.saved, summary=verdict)
