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
preset = "smoke"
results_dir = "results/smoke"
record_path = ""  # where the runner wants the record; empty when run by hand
episodes = 20  # dataset episodes, as in the a3 notebook (paper: 10,000)
dataset_seed = 0  # the dataset's seed
n_goals = 5  # test goals, as in the a3 notebook (paper: 100)
eval_goals: int | None = None  # plan on the first eval_goals of them only (None: all), as in a2
goal_seed = 2021  # seed of the test goals
latent = 256  # C.1: latent size
kl_weight = 1e-5  # C.1: weight of the KL term
iterations = 20  # updates (C.1: 3,125,000, 1,000 epochs)
batch_size = 32  # C.1
lr = 3e-4  # C.1: the Q-distance's optimiser and learning rate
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
from mbold.distances import diagnostics, vae
from mbold.envs.testgoals import GoalConfig, load_or_make
from mbold.evaluate import summarise
from mbold.planning import CEMConfig, run_on_goals

figs = results.Figures(results_dir, f"c1_vae_distance-{task}-s{seed}")
ds = collect(CollectConfig(task=task, episodes=episodes, seed=dataset_seed))
goals = load_or_make(GoalConfig(task=task, n_goals=n_goals, seed=goal_seed))
cfg = vae.VAEConfig(latent=latent, kl_weight=kl_weight, lr=lr, batch_size=batch_size, iterations=iterations,
                    log_every=log_every, checkpoint_every=checkpoint_every)
model, log = vae.fit(ds, cfg, seed=seed, device=device)
train_seconds = float(log["seconds"].iloc[-1])
print(f"{iterations} updates in {train_seconds:.0f} s on {model.device}")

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
diag = diagnostics.summary(model.distance, ds, "val", n=eval_pairs, p=p, seed=seed)
a1 = results.read_record(results_dir, "a1_distance", task, seed)
pd.DataFrame({"vae latent distance": diag, "mbold Q-distance (a1)": {k: a1["diagnostics"][k] for k in diag}}).T

# %% [markdown]
# ## Planning with it
# MBOLD's video model and CEM, the latent distance of the final imagined frame to
# the goal as the cost.

# %%
a2 = results.read_record(results_dir, "a2_mpc", task, seed)
vid = video.from_record(ds, a2, device=device)
cem_cfg = CEMConfig(**a2["planner"])  # the planner MBOLD used (a2)
out = run_on_goals(task, vid.imagine, model.cost, goals, cem_cfg, seed=seed, name="vae_distance",
                   limit=eval_goals, gifs=n_gifs, gif_dir=f"{results_dir}/gifs/c1_vae_distance-{task}-s{seed}")
mbold = summarise(tables.mbold_run(a2)["per_goal"][:out["n_goals"]])
ours = summarise(out["per_goal"])
verdict = tables.beside_mbold("the VAE latent distance", task, ours, mbold, diag, a1["diagnostics"])
print(verdict)
pd.DataFrame({"vae distance": ours, "mbold (a2, same goals)": mbold}).T

# %% [markdown]
# ## Beside the paper
# The appendix gives C.1's settings, not its outcome; the paper's comparison of
# costs (in its main text) has this distance behind MBOLD's. A reason to expect it:
# pixels that look alike are not states that are near in steps, and the latent
# space weighs the arm, which covers most pixels, far above a small object or the
# door. The sentence above sets ours beside that.

# %%
if record_path:
    results.write_record(record_path, **out,
                         config=asdict(cfg), train_seconds=train_seconds, diagnostics=diag,
                         learning_curve=train.curve(log, "vae/loss"),
                         video_record=f"a2_mpc-{task}-s{seed}", figures=figs.saved, summary=verdict)
