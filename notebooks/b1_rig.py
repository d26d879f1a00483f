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
# # B.1 RIG: soft actor-critic in a VAE's latent space
#
# Reinforcement learning with imagined goals (Nair et al. 2018), as the appendix
# adapts it: a beta-VAE (latent 8, beta 1e-3) learned from the offline dataset's
# frames and then frozen, and soft actor-critic learning online in the simulator
# with the VAE's codes as observations and goals, goals drawn from the prior
# N(0, I), the reward the negative distance between codes, and each transition
# replayed again with the latent its episode ended in as the goal. It is the only
# method of the study that gathers its own experience. At test time the goal
# image's code is the goal.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed (VAE and SAC), and the seed of the MBOLD run compared with
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, device
vae_model: dict | None = None  # B.1's VAE (mbold.policies.rig.VAEConfig)
method: dict | None = None  # B.1's latent MDP and SAC (mbold.policies.rig.RIGConfig)
evaluation: dict | None = None  # GIFs (mbold.study.manifest.Evaluation)

# %%
import time
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mbold.learning import train
from mbold.distances import vae
from mbold.evaluate import evaluate, summarise
from mbold.study.session import Session
from mbold.policies import rig

nb = Session("b1_rig", task, seed, preset, results_dir, record_path, study=study, vae_model=vae_model, method=method,
             evaluation=evaluation)
figs, ds, goals = nb.figs, nb.dataset, nb.goals
vae_cfg, cfg = nb.config("vae_model"), nb.config("method")
latent, env_steps = vae_cfg.latent, cfg.env_steps
encoder, vae_log = vae.fit(ds, vae_cfg, seed=seed)
vae_seconds = float(vae_log["seconds"].iloc[-1])
print(f"VAE: {vae_cfg.iterations} updates in {vae_seconds:.0f} s on {encoder.device}")

# %% [markdown]
# ## The VAE and its latent space
# Validation frames (top) beside their reconstructions from the latent mean
# (bottom); then the validation frames' latent means per dimension beside the
# prior N(0, I) that training goals are drawn from. Where the codes of real frames
# fill only part of the prior, many training goals are codes no frame has.

# %%
shown = vae.frames(ds, "val", np.random.default_rng(seed), 6)["obs"]
recon = encoder.reconstruct(shown)
fig, axes = plt.subplots(2, 6, figsize=(9, 3.2))
for i in range(6):
    axes[0, i].imshow(shown[i]); axes[1, i].imshow(recon[i])
for ax in axes.ravel():
    ax.axis("off")
figs.save(fig, "reconstructions")
codes = rig.latent(encoder, vae.frames(ds, "val", np.random.default_rng(seed + 1), 1000)["obs"])
prior = np.random.default_rng(seed).standard_normal((100_000, latent))
fig, ax = plt.subplots(figsize=(7, 3))
ax.violinplot([prior[:, d] for d in range(latent)], positions=np.arange(latent) - 0.2, widths=0.35)
ax.violinplot([codes[:, d] for d in range(latent)], positions=np.arange(latent) + 0.2, widths=0.35)
ax.set(xlabel="latent dimension (left: prior N(0, 1); right: codes of validation frames)", ylabel="value")
fig.tight_layout()
figs.save(fig, "latents")
latent_spread = {"code_std_per_dim": codes.std(0).round(3).tolist(),
                 "code_mean_abs_per_dim": np.abs(codes.mean(0)).round(3).tolist()}
latent_spread

# %% [markdown]
# ## Soft actor-critic online in the latent MDP
# Stable-Baselines3's SAC with `HerReplayBuffer` ("final" goals), every MLP six
# hidden layers of 256, gamma 0.95. The cost of one environment step without
# learning (physics, rendering the frame, encoding it) is measured first, then the
# whole training's rate, updates included.

# %%
step_seconds = rig.seconds_per_env_step(task, encoder, seed=seed)
policy, log = rig.fit(task, encoder, ds, goals, cfg, seed=seed)
train_seconds = float(log["seconds"].iloc[-1])
throughput = {"env_steps": env_steps, "train_seconds": train_seconds,
              "env_steps_per_second": env_steps / train_seconds,
              "ms_per_env_step_without_learning": 1e3 * step_seconds,
              "ms_per_update": 1e3 * (train_seconds - env_steps * step_seconds) / max(int(log["sac_updates"].iloc[-1]), 1)}
print(f"SAC: {env_steps} env steps in {train_seconds:.0f} s ({throughput['env_steps_per_second']:.1f} per second; "
      f"{throughput['ms_per_env_step_without_learning']:.1f} ms of each without learning)")
fig, axes = plt.subplots(1, 3, figsize=(12, 3))
axes[0].plot(log["env_steps"], log["return"]); axes[0].set(title="return (last 10 episodes, prior goals)")
axes[1].plot(log["env_steps"], log["test_success"], marker="o")
axes[1].set(title=f"success on the first {cfg.eval_goals} test goals", ylim=(-0.05, 1.05))
axes[2].plot(log["env_steps"], log["critic_loss"]); axes[2].set(title="critic loss", yscale="log")
for ax in axes:
    ax.set_xlabel("env steps")
fig.tight_layout()
figs.save(fig, "learning-curve")
pd.DataFrame([throughput])

# %% [markdown]
# ## On the test goals
# 30 steps from each goal's start state, acting with the policy's mean action
# towards the goal image's code.

# %%
t0 = time.perf_counter()
rows = evaluate(task, policy, goals, gifs=nb.evaluation.n_gifs, gif_dir=nb.gif_dir(),
                resume=nb.progress("rig"))
eval_seconds = time.perf_counter() - t0
out = summarise(rows)
nb.beside_references({"rig": rows})

# %% [markdown]
# ## Beside the paper
# The appendix gives B.1's settings, not its outcome; in the paper's comparison
# (its main text) RIG is among the weaker baselines. Two reasons to expect it: an
# 8-dimensional code of the whole image is dominated by the arm, so the latent
# reward says little about a small object or the door, and goals drawn from the
# prior are often codes no real frame has (the latent figure above shows how far
# the two spread apart). The sentences below set ours beside MBOLD's.

# %%
record = nb.close(**out, per_goal=rows, config=asdict(cfg), vae_config=asdict(vae_cfg), vae_seconds=vae_seconds,
                  train_seconds=train_seconds, eval_seconds=eval_seconds, throughput=throughput,
                  latent_spread=latent_spread,
                  test_curve={"env_steps": log["env_steps"].tolist(), "success": log["test_success"].tolist(),
                              "goals": cfg.eval_goals},
                  learning_curve=train.curve(log, "critic_loss"))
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
    return [f"RIG reaches {r['success_rate']:.0%} of all {r['n_goals']} {task} goals after "
            f"{r['throughput']['env_steps']:,} online steps. " + compare.beside_mbold("RIG", task, r["per_goal"],
                                                                                     findings.mbold_rows(up))]


STUDY = Notebook(
    reads=("a3_environments", "a2_mpc"),
    settings={"vae_model": "mbold.policies.rig:VAEConfig", "method": "mbold.policies.rig:RIGConfig"},
    outcomes={"RIG": ("", MAIN)}, curves={"RIG soft Q (critic loss)": "learning_curve"},
    record={**ON_GOALS, **TRAINED, "vae_config": dict, "vae_seconds": NUMBER, "eval_seconds": NUMBER,
            "throughput": dict, "latent_spread": dict, "test_curve": dict},
    said=said)
