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
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, device
method: dict | None = None  # B.3's training (mbold.policies.gcbc.GCBCConfig)
evaluation: dict | None = None  # validation pairs of the action error, GIFs (mbold.study.manifest.Evaluation)

# %%
import time
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np

from mbold.learning import train
from mbold.evaluate import evaluate, summarise
from mbold.data.goals import uniform_pairs
from mbold.study.session import Session
from mbold.policies import gcbc

nb = Session("b3_gcbc", task, seed, preset, results_dir, record_path, study=study, method=method, evaluation=evaluation)
figs, ds, goals, cfg = nb.figs, nb.dataset, nb.goals, nb.config("method")
policy, log = gcbc.fit(ds, cfg, seed=seed)
train_seconds = float(log["seconds"].iloc[-1])
print(f"{cfg.iterations} updates in {train_seconds:.0f} s on {policy.device}")

# %% [markdown]
# ## Training and held-out action error
# The mean squared action error on validation pairs, beside two references: the
# error of always predicting 0 (the random policy's mean action) and the spread of
# the data's actions. A policy that beats the zero action has learned something
# about which way the goal lies.

# %%
val = uniform_pairs(ds, "val", np.random.default_rng(seed), nb.evaluation.eval_pairs)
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
rows = evaluate(task, policy, goals, gifs=nb.evaluation.n_gifs, gif_dir=nb.gif_dir(),
                resume=nb.progress("gcbc"))
eval_seconds = time.perf_counter() - t0
out = summarise(rows)
nb.beside_references({"gcbc": rows})

# %% [markdown]
# ## Beside the paper
# The appendix gives B.3's settings, not its outcome; the paper's comparison (in
# its main text) has GCBC a weak baseline on every task: random actions carry
# little information about the way to a goal. The sentences below set ours beside
# MBOLD's; the tables notebook gathers the seeds.

# %%
record = nb.close(**out, per_goal=rows, config=asdict(cfg), train_seconds=train_seconds, eval_seconds=eval_seconds,
                  action_error=err, learning_curve=train.curve(log, "gcbc/mse"))
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import compare, findings
from mbold.study.manifest import MAIN, Notebook
from mbold.study.schema import NUMBER, ON_GOALS, TRAINED


def said(task: str, r: dict, up: dict) -> list[str]:
    """The sentences that judge a run of this notebook, from its record and those it read."""
    return [f"GCBC reaches {r['success_rate']:.0%} of all {r['n_goals']} {task} goals. "
            + compare.beside_mbold("GCBC", task, r["per_goal"], findings.mbold_rows(up))]


STUDY = Notebook(
    reads=("a3_environments", "a2_mpc"), settings={"method": "mbold.policies.gcbc:GCBCConfig"},
    evaluation=("eval_pairs", "n_gifs"), outcomes={"GCBC": ("", MAIN)}, curves={"GCBC": "learning_curve"},
    record={**ON_GOALS, **TRAINED, "eval_seconds": NUMBER, "action_error": dict},
    said=said)
