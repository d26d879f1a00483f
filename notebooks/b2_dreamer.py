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
# # B.2 Goal-conditioned Dreamer, learned offline
#
# Dreamer (Hafner et al. 2020) learns a latent world model from images and a policy
# by backpropagating imagined returns through it. As in B.2 its dynamics know
# nothing of the goal, while the reward, value and actor networks each read the goal
# image through their own convolutional encoder; everything is learned by replaying
# the study's fixed random-policy dataset, with each sequence's goal a frame of its
# own trajectory. The reward is the negative pixel MSE to the goal image; on
# reaching the notebook also trains B.2's second variant, the negative distance of
# the end effector to the goal's, which reads the true state.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed, and the seed of the MBOLD run compared with
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, device
method: dict | None = None  # B.2's Dreamer (mbold.policies.dreamer.DreamerConfig; its reward is set per run below)
evaluation: dict | None = None  # learning curve, the end-effector reward run, GIFs (mbold.study.manifest.Evaluation)

# %%
import time
from dataclasses import asdict, replace

import matplotlib.pyplot as plt
import numpy as np
import torch

from mbold.learning import train
from mbold.planning import video
from mbold.evaluate import evaluate, summarise
from mbold.study.session import Session
from mbold.policies import dreamer

nb = Session("b2_dreamer", task, seed, preset, results_dir, record_path, study=study, method=method,
             evaluation=evaluation)
figs, ds, goals, ev = nb.figs, nb.dataset, nb.goals, nb.evaluation
iterations = nb.config("method").iterations
rewards = ["pixel_mse"] + (["ee_distance"] if task == "reach" and ev.hand_reward else [])
learners, logs, configs = {}, {}, {}
for reward in rewards:
    configs[reward] = replace(nb.config("method"), reward=reward)
    learners[reward], logs[reward] = dreamer.fit(ds, configs[reward], seed=seed, goals=goals,
                                                 curve_goals=ev.curve_goals, curve_every=ev.curve_every)
    seconds = float(logs[reward]["seconds"].iloc[-1])
    print(f"{reward}: {iterations} updates in {seconds:.0f} s ({seconds / iterations:.2f} s each) "
          f"on {learners[reward].device}")

# %% [markdown]
# ## Training
# The world model's terms (image and reward negative log-likelihoods, the KL before
# the free nats), the actor's and value's losses, the imagined lambda-return of the
# first step, and the success rate on the first test goals along training.

# %%
panels = [("model/image_nll", "image NLL", "log"), ("model/reward_nll", "reward NLL", "log"),
          ("model/kl", "KL (free nats 3)", "linear"), ("imagined/return", "imagined return", "linear"),
          ("value/loss", "value loss", "log"), ("test_success", f"success, first {ev.curve_goals} test goals", "linear")]
fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3))
for reward, log in logs.items():
    for ax, (col, title, scale) in zip(axes, panels):
        rows = log[log[col].notna()] if col in log else log.iloc[:0]
        ax.plot(rows["update"], rows[col] if len(rows) else [], marker="o" if col == "test_success" else None,
                label=reward)
        ax.set(title=title, xlabel="update", yscale=scale)
axes[0].legend()
fig.tight_layout()
figs.save(fig, "training")

# %% [markdown]
# ## The world model's open-loop predictions
# Validation sequences: the first 5 frames are filtered (reconstructions), the rest
# predicted from the dataset's actions alone, beside the real frames; then the PSNR
# per predicted step against copying the last context frame.

# %%
context = 5
rng = np.random.default_rng(seed)
val = dreamer.sequences(ds, "val", rng, 16, dreamer.FRAMES, "pixel_mse")
model = learners["pixel_mse"]
pred = model.open_loop(val["obs"], val["prev_action"], context=context)
to01 = lambda x: torch.as_tensor(x).float().div(255.0).movedim(-1, -3)
truth = to01(val["obs"][:, context:])
open_loop = {"psnr": video.psnr(to01(pred[:, context:]), truth).mean(0).tolist(),
             "psnr_copy": video.psnr(to01(val["obs"][:, context - 1:context]).expand_as(truth), truth).mean(0).tolist()}
shown = [0, 2, 4, 6, 10, 15, 20, 25, 30]
fig, axes = plt.subplots(4, len(shown), figsize=(1.3 * len(shown), 5.6))
for row in range(2):
    for j, t in enumerate(shown):
        axes[2 * row, j].imshow(val["obs"][row, t]); axes[2 * row + 1, j].imshow(pred[row, t])
        axes[2 * row, j].set_title(f"t={t}", fontsize=8)
    axes[2 * row, 0].set_ylabel("real"); axes[2 * row + 1, 0].set_ylabel("model")
for ax in axes.ravel():
    ax.set_xticks([]); ax.set_yticks([])
figs.save(fig, "open-loop")
fig, ax = plt.subplots(figsize=(5, 3))
steps = np.arange(1, len(open_loop["psnr"]) + 1)
ax.plot(steps, open_loop["psnr"], label="world model"); ax.plot(steps, open_loop["psnr_copy"], label="copy last frame")
ax.set(xlabel="steps after the context", ylabel="PSNR (dB)"); ax.legend()
fig.tight_layout()
figs.save(fig, "open-loop-psnr")
print(f"open-loop PSNR {np.mean(open_loop['psnr']):.1f} dB against {np.mean(open_loop['psnr_copy']):.1f} "
      f"for copying the last context frame (mean over {len(steps)} steps)")

# %% [markdown]
# ## On the test goals
# 30 steps from each goal's start state, filtering the frames and acting with the
# actor's mean action towards the goal image.

# %%
runs, rows_of = {}, {}
t0 = time.perf_counter()
for reward, learner in learners.items():
    rows_of[reward] = evaluate(task, dreamer.DreamerPolicy(learner), goals,
                               gifs=ev.n_gifs if reward == "pixel_mse" else 0, gif_dir=nb.gif_dir(),
                               resume=nb.progress(f"dreamer-{reward}"))
    runs[reward] = {**summarise(rows_of[reward]), "per_goal": rows_of[reward], "config": asdict(configs[reward]),
                    "train_seconds": float(logs[reward]["seconds"].iloc[-1]),
                    "learning_curve": train.curve(logs[reward], "model/loss"),
                    "test_curve": train.curve(logs[reward], "test_success") if "test_success" in logs[reward] else None}
eval_seconds = time.perf_counter() - t0
main = runs["pixel_mse"]
nb.beside_references({f"dreamer ({r})": rows for r, rows in rows_of.items()})

# %% [markdown]
# ## Beside the paper
# The appendix gives B.2's settings, not its outcome: it says that Dreamer struggles
# to learn with a pixel MSE reward, and that on reaching the end-effector reward,
# which reads the true state, does better. The sentences below set ours beside MBOLD's.

# %%
record = nb.close(success_rate=main["success_rate"], n_goals=main["n_goals"],
                  mean_final_distance=main["mean_final_distance"], runs=runs, open_loop=open_loop,
                  eval_seconds=eval_seconds, learning_curve=main["learning_curve"])
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import compare, findings
from mbold.study.manifest import MAIN, Notebook
from mbold.study.schema import NUMBER, OUTCOME


def said(task: str, r: dict, up: dict) -> list[str]:
    """The sentences that judge a run of this notebook, from its record and those it read."""
    main, runs = r["runs"]["pixel_mse"], r["runs"]
    return [f"Dreamer (pixel MSE reward) reaches {main['success_rate']:.0%} of all {main['n_goals']} {task} goals"
            + (f", with the end-effector reward {runs['ee_distance']['success_rate']:.0%}" if "ee_distance" in runs
               else "")
            + f", after {main['config']['iterations']:,} updates. "
            + compare.beside_mbold("Dreamer", task, main["per_goal"], findings.mbold_rows(up))]


STUDY = Notebook(
    reads=("a3_environments", "a2_mpc"), settings={"method": "mbold.policies.dreamer:DreamerConfig",
                                                    "evaluation": "mbold.study.manifest:CurveEvaluation"},
    evaluation=("curve_every", "curve_goals", "hand_reward", "n_gifs"),
    outcomes={"Dreamer": ("runs.pixel_mse", MAIN), "Dreamer, end-effector reward": ("runs.ee_distance", MAIN)},
    curves={"Dreamer world model": "learning_curve"},
    record={**OUTCOME, "runs": dict, "open_loop": dict, "eval_seconds": NUMBER, "learning_curve": dict},
    said=said)
