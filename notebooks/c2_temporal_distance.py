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
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, goals planned for, device
method: dict | None = None  # C.2's regression (mbold.distances.temporal.TemporalConfig)
evaluation: dict | None = None  # validation pairs, GIFs (mbold.study.manifest.Evaluation)

# %%
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np

from mbold.learning import train
from mbold.distances import diagnostics, temporal
from mbold.study.session import Session

nb = Session("c2_temporal_distance", task, seed, preset, results_dir, record_path, study=study, method=method,
             evaluation=evaluation)
figs, ds, cfg = nb.figs, nb.dataset, nb.config("method")
model, log = temporal.fit(ds, cfg, seed=seed)
train_seconds = float(log["seconds"].iloc[-1])
print(f"{cfg.iterations} updates in {train_seconds:.0f} s on {model.device}")

# %% [markdown]
# ## Training, and what it predicts
# The regression loss, then the predicted distance of validation pairs against
# their true number of steps: it should rise with the steps and flatten at the cap.

# %%
pairs = diagnostics.spearman_vs_steps(model.distance, ds, "val", n=nb.evaluation.eval_pairs, seed=seed)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
axes[0].plot(log["update"], log["temporal/mse"]); axes[0].set(title="l2 loss", xlabel="update", yscale="log")
axes[1].scatter(pairs["true_steps"], pairs["predicted"], s=4, alpha=0.3)
axes[1].plot([1, 30], np.minimum([1, 30], cfg.maxdist), "k--", lw=1, label="min(steps, maxdist)")
axes[1].set(xlabel="true steps", ylabel="predicted distance", title=f"Spearman {pairs['spearman']:.2f}")
axes[1].legend()
fig.tight_layout()
figs.save(fig, "training")

# %% [markdown]
# ## Diagnostics beside the Q-distance's
# Spearman correlation with the true steps and the AUC of future against negative
# goals (A.1's diagnostics, the same validation pairs as the a1 notebook's).

# %%
diag, table = nb.diagnostics(model.distance, "temporal regression")
table

# %% [markdown]
# ## Planning with it
# MBOLD's video model and CEM, the regressed distance of the final imagined frame
# to the goal as the cost.

# %%
out, table = nb.beside_mbold(model.cost, "temporal_distance", "the temporal regression")
table

# %% [markdown]
# ## Beside the paper
# The appendix gives C.2's settings, not its outcome; the paper's comparison of
# costs (in its main text) has this distance behind MBOLD's. Reasons to expect it:
# the random policy's step counts overstate how far states are, and without
# negative goals the regression can ignore the objects when the arm pose agrees.
# The sentences below set ours beside that.

# %%
record = nb.close(**out, config=asdict(cfg), train_seconds=train_seconds, diagnostics=diag,
                  learning_curve=train.curve(log, "temporal/mse"), video_record=f"a2_mpc-{task}-s{seed}")
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import findings
from mbold.study.manifest import A2, ABLATION, PLANS, Notebook
from mbold.study.schema import DISTANCE, PLANNED

STUDY = Notebook(
    reads=A2, settings={"method": "mbold.distances.temporal:TemporalConfig"}, evaluation=("eval_pairs", "n_gifs"),
    shared=PLANS, outcomes={"temporal distance regression": ("", ABLATION)},
    curves={"temporal distance regression": "learning_curve"},
    diagnostics={"temporal distance regression": "diagnostics"}, record={**PLANNED, **DISTANCE, "video_record": str},
    said=findings.beside("the temporal regression", diagnosed=True))
