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
# # C.1 A latent distance: planning with a VAE's codes
#
# The ablation of MBOLD's distance with the most common alternative: encode the
# final imagined frame and the goal image with a beta-VAE trained on the dataset's
# frames and use the squared distance between their codes as the cost. Same video
# model, planner and test goals as MBOLD (A.2); only the cost changes. A latent
# distance measures how different two images look, not how many steps apart
# they are.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed, and the seed of the MBOLD run compared with
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, goals planned for, device
method: dict | None = None  # C.1's beta-VAE (mbold.distances.vae.VAEConfig)
evaluation: dict | None = None  # validation pairs, GIFs (mbold.study.manifest.Evaluation)

# %%
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np

from mbold.learning import train
from mbold.distances import vae
from mbold.study.session import Session

nb = Session("c1_vae_distance", task, seed, preset, results_dir, record_path, study=study, method=method,
             evaluation=evaluation)
figs, ds, cfg = nb.figs, nb.dataset, nb.config("method")
model, log = vae.fit(ds, cfg, seed=seed)
train_seconds = float(log["seconds"].iloc[-1])
print(f"{cfg.iterations} updates in {train_seconds:.0f} s on {model.device}")

# %% [markdown]
# ## Training and reconstructions
# The pixel term and the KL term of the loss, and validation frames (top) beside
# their reconstructions from the latent mean (bottom).

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 3))
axes[0].plot(log["update"], log["vae/pixel"]); axes[0].set(title="pixel error (1/HW ||s - s_hat||^2)", yscale="log")
axes[1].plot(log["update"], log["vae/kl"]); axes[1].set(title="KL to N(0, I)")
for ax in axes:
    ax.set_xlabel("update")
fig.tight_layout()
figs.save(fig, "training")
shown = vae.frames(ds, "val", np.random.default_rng(seed), 6)["obs"]
recon = model.reconstruct(shown)
fig, axes = plt.subplots(2, 6, figsize=(9, 3.2))
for i in range(6):
    axes[0, i].imshow(shown[i]); axes[1, i].imshow(recon[i])
for ax in axes.ravel():
    ax.axis("off")
figs.save(fig, "reconstructions")

# %% [markdown]
# ## Does the latent distance measure steps?
# The A.1 diagnostics for this cost: Spearman correlation with the true number of
# steps within validation trajectories, and the AUC of telling future goals from
# negative goals (frames with the same arm pose from other trajectories).

# %%
diag, table = nb.diagnostics(model.distance, "vae latent distance")
table

# %% [markdown]
# ## Planning with it
# MBOLD's video model and CEM, the latent distance of the final imagined frame to
# the goal as the cost.

# %%
out, table = nb.beside_mbold(model.cost, "vae_distance", "the VAE latent distance")
table

# %% [markdown]
# ## Beside the paper
# The appendix gives C.1's settings, not its outcome; the paper's comparison of
# costs (in its main text) has this distance behind MBOLD's. A reason to expect it:
# pixels that look alike are not states that are near in steps, and the latent
# space weighs the arm, which covers most pixels, far above a small object or the
# door. The sentences below set ours beside that.

# %%
record = nb.close(**out, config=asdict(cfg), train_seconds=train_seconds, diagnostics=diag,
                  learning_curve=train.curve(log, "vae/loss"), video_record=f"a2_mpc-{task}-s{seed}")
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import findings
from mbold.study.manifest import A2, ABLATION, PLANS, Notebook
from mbold.study.schema import DISTANCE, PLANNED

STUDY = Notebook(
    reads=A2, settings={"method": "mbold.distances.vae:VAEConfig"}, evaluation=("eval_pairs", "n_gifs"), shared=PLANS,
    outcomes={"VAE distance": ("", ABLATION)}, curves={"VAE distance": "learning_curve"},
    diagnostics={"VAE distance": "diagnostics"}, record={**PLANNED, **DISTANCE, "video_record": str},
    said=findings.beside("the VAE latent distance", diagnosed=True))
