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
# # B.3 Goal-conditioned behaviour cloning
#
# The simplest way to use the random-policy data for reaching goals: relabel each
# transition with a frame that its trajectory reaches later and regress the action
# taken, a = pi(s, g), with A.1's actor network. Random actions are a poor teacher
# for a goal that is far away, so GCBC answers the question whether the data
# alone, without a distance or a model, already solve the tasks.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed
preset = "smoke"
results_dir = "results/smoke"
record_path = ""  # where the runner wants the record; empty when run by hand
episodes = 20  # dataset episodes, as in the a3 notebook (paper: 10,000)
dataset_seed = 0  # the dataset's seed
n_goals = 5  # test goals, as in the a3 notebook (paper: 100)
goal_seed = 2021  # seed of the test goals
iterations = 20  # updates (B.3: 3,125,000, 1,000 epochs)
batch_size = 32  # B.3
lr = 3e-4  # B.3: the Q-distance's optimiser and learning rate
log_every = 5  # updates per row of the training log
checkpoint_every = 10  # updates per checkpoint
eval_pairs = 200  # validation pairs for the action error
n_gifs = 2  # episode GIFs
device = "auto"  # auto: CUDA when available

# %%
import time
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mbold import results, tables, train
from mbold.data import CollectConfig, collect
from mbold.envs.testgoals import GoalConfig, load_or_make
from mbold.evaluate import evaluate, summarise
from mbold.goals import uniform_pairs
from mbold.policies import gcbc

figs = results.Figures(results_dir, f"b3_gcbc-{task}-s{seed}")
ds = collect(CollectConfig(task=task, episodes=episodes, seed=dataset_seed))
goals = load_or_make(GoalConfig(task=task, n_goals=n_goals, seed=goal_seed))
cfg = gcbc.GCBCConfig(lr=lr, batch_size=batch_size, iterations=iterations, log_every=log_every,
                      checkpoint_every=checkpoint_every)
policy, log = gcbc.fit(ds, cfg, seed=seed, device=device)
train_seconds = float(log["seconds"].iloc[-1])
print(f"{iterations} updates in {train_seconds:.0f} s on {policy.device}")

# %% [markdown]
# ## Training and held-out action error
# The mean squared action error on validation pairs, beside two references: the
# error of always predicting 0 (the random policy's mean action) and the spread of
# the data's actions. A policy that beats the zero action has learned something
# about which way the goal lies.

# %%
val = uniform_pairs(ds, "val", np.random.default_rng(seed), eval_pairs)
pred = policy.policy(val["obs"], val["goal"])
err = {"val_mse": float(((pred - val["action"]) ** 2).mean()), "zero_action_mse": float((val["action"] ** 2).mean())}
fig, ax = plt.subplots(figsize=(5, 3))
ax.plot(log["update"], log["gcbc/mse"], label="train")
ax.axhline(err["val_mse"], color="C1", ls="--", label="validation (final)")
ax.axhline(err["zero_action_mse"], color="k", ls=":", label="zero action")
ax.set(xlabel="update", ylabel="squared action error", title=f"GCBC {task}"); ax.legend()
fig.tight_layout()
figs.save(fig, "training")
err

# %% [markdown]
# ## On the test goals
# 30 steps from each goal's start state, acting with pi(s_t, goal image).

# %%
t0 = time.perf_counter()
rows = evaluate(task, policy, goals, progress=True, gifs=n_gifs, gif_dir=f"{results_dir}/gifs/b3_gcbc-{task}-s{seed}")
eval_seconds = time.perf_counter() - t0
out = summarise(rows)
table = pd.DataFrame({"gcbc": out}).T
a3 = results.read_record(results_dir, "a3_environments", task, dataset_seed)
for ctrl, o in a3["controllers"].items():
    table.loc[f"{ctrl} (a3)"] = pd.Series(summarise(o["per_goal"]))
a2 = results.read_record(results_dir, "a2_mpc", task, seed)
mbold = summarise(tables.mbold_run(a2)["per_goal"])
same = summarise(rows[:mbold["n_goals"]])
table.loc["gcbc (MBOLD's goals)"] = pd.Series(same)
table.loc["mbold (a2)"] = pd.Series(mbold)
verdict = (f"GCBC reaches {out['success_rate']:.0%} of all {out['n_goals']} {task} goals. "
           + tables.beside_mbold("GCBC", task, same, mbold))
print(verdict)
table

# %% [markdown]
# ## Beside the paper
# The appendix gives B.3's settings, not its outcome; the paper's comparison (in
# its main text) has GCBC a weak baseline on every task: random actions carry
# little information about the way to a goal. The sentence above sets ours beside
# MBOLD's; the tables notebook gathers the seeds.

# %%
if record_path:
    results.write_record(record_path, **out, per_goal=rows, config=asdict(cfg), train_seconds=train_seconds,
                         eval_seconds=eval_seconds, action_error=err, figures=figs.saved,
                         learning_curve=train.curve(log, "gcbc/mse"), summary=verdict)
