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
# # A.2 Model-predictive control with the learned distance
#
# MBOLD plans in image space. An action-conditioned video prediction model
# imagines, from the last two real frames, the 13 frames that each of 200 sampled
# action sequences would produce; CEM keeps the 10 sequences whose final imagined
# frame the Q-distance of A.1 judges closest to the goal image, refits, repeats 3
# times, executes 6 actions and replans (Table 3).
#
# This notebook trains the video model for one task (shared by every seed and
# every cost that plans with it), measures how well it predicts, and evaluates
# MBOLD on the task's fixed test goals (the cpu preset plans on the first `eval_goals` of
# the 100), with the replanning ablation of A.2 and a ladder of planners that
# tells which stage loses the goals.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # the Q-distance's training seed (a1 notebook) and the planner's
preset = "smoke"
results_dir = "results/smoke"
record_path = ""  # where the runner wants the record; empty when run by hand
episodes = 20  # dataset episodes, as in the a3 notebook (paper: 10,000)
dataset_seed = 0  # the dataset's seed
n_goals = 5  # test goals, as in the a3 notebook (paper: 100)
eval_goals: int | None = None  # plan on the first eval_goals of them only (None: all)
goal_seed = 2021  # seed of the test goals
video_width = 4  # channels of the video model's first layer
cdna_kernels = 4  # CDNA-transformed candidates per frame
video_iterations = 10  # video model updates
video_batch_size = 16  # reference notes: batch 16
video_lr = 1e-3  # reference notes: Adam 1e-3
sampling_k = 2000.0  # scheduled sampling's inverse-sigmoid parameter
video_seed = 0  # one video model per task, shared by the seeds
video_eval_windows = 16  # validation windows for PSNR and SSIM
samples = 200  # Table 3: CEM samples per iteration
cem_iterations = 3  # Table 3
elites = 10  # Table 3
horizon = 13  # Table 3
execute = 6  # Table 3: actions executed per plan
cem_clip_to_episode = True  # no plan imagines past the episode's last step (the release's rule)
cem_executed = "best"  # execute the "best" sample of the last iteration (release) or the final "mean"
cem_refit_std = False  # refit the std to the elites (release: no)
cem_elite_weights = "exp"  # the elites' mean weighted by "exp" of minus the cost (release) or "uniform"
cem_zero_first_action = True  # a zero action at t = 0, then plans from two real frames (release)
replan_ablation = True  # also plan every 13 steps (A.2's ablation)
ladder_goals = 1  # first goals also planned with the true simulator (the ladder's first two rungs)
n_gifs = 2  # episode GIFs
device = "auto"  # auto: CUDA when available

# %%
from dataclasses import asdict, replace

import matplotlib.pyplot as plt
from IPython.display import display
import numpy as np
import pandas as pd

from mbold import results, tables, train, video
from mbold.data import CollectConfig, collect
from mbold.distances import qfunction
from mbold.envs import make
from mbold.envs.testgoals import GoalConfig, load_or_make
from mbold.evaluate import summarise
from mbold.planning import CEMConfig, SimulatorModel, TrueCost, run_on_goals

figs = results.Figures(results_dir, f"a2_mpc-{task}-s{seed}")
ds = collect(CollectConfig(task=task, episodes=episodes, seed=dataset_seed))
goals = load_or_make(GoalConfig(task=task, n_goals=n_goals, seed=goal_seed))
a1 = results.read_record(results_dir, "a1_distance", task, seed)
qdist, _ = qfunction.fit(task, ds, qfunction.QConfig(**a1["config"]), seed=seed, device=device)
vcfg = video.VideoConfig(width=video_width, cdna_kernels=cdna_kernels, iterations=video_iterations,
                         batch_size=video_batch_size, lr=video_lr, sampling_k=sampling_k)
vid, vlog = video.fit(ds, vcfg, seed=video_seed, device=device)
video_seconds = float(vlog["seconds"].iloc[-1])
inference_dtype = str(vid.inference_dtype).removeprefix("torch.")  # what the planner imagines in
print(f"video model: {sum(p.numel() for p in vid.model.parameters()):,} parameters, "
      f"{video_iterations} updates in {video_seconds:.0f} s on {vid.device}; the planner imagines in {inference_dtype}")

# %% [markdown]
# ## The video model
# Its training loss, then per predicted step the PSNR and SSIM of its open-loop
# predictions on validation windows, against copying the last real frame: a model
# that learned the dynamics beats the copy, most of all where things move.

# %%
pred = video.evaluate_prediction(vid, ds, "val", n=video_eval_windows, seed=seed)
fig, axes = plt.subplots(1, 3, figsize=(15, 3.2))
axes[0].plot(vlog["update"], vlog["video/l1"]); axes[0].set(title="L1 training loss", xlabel="update", yscale="log")
steps_ahead = np.arange(1, len(pred["psnr"]) + 1)
for ax, m in zip(axes[1:], ("psnr", "ssim")):
    ax.plot(steps_ahead, pred[m], "o-", label="video model")
    ax.plot(steps_ahead, pred[f"{m}_copy"], "s--", label="copy last frame")
    ax.set(title=m.upper(), xlabel="steps ahead"); ax.legend()
fig.tight_layout()
figs.save(fig, "video-metrics")
fig, axes = plt.subplots(4, len(steps_ahead), figsize=(1.2 * len(steps_ahead), 5.2))
for i in range(2):
    for t in range(len(steps_ahead)):
        axes[2 * i, t].imshow(pred["true"][i, t]); axes[2 * i + 1, t].imshow(pred["predicted"][i, t])
        axes[2 * i, t].set_title(f"+{t + 1}", fontsize=7)
    axes[2 * i, 0].set_ylabel("real", fontsize=8); axes[2 * i + 1, 0].set_ylabel("predicted", fontsize=8)
for ax in axes.ravel():
    ax.set_xticks([]); ax.set_yticks([])
figs.save(fig, "video-strips")
video_metrics = {k: [float(v) for v in pred[k]] for k in ("psnr", "ssim", "psnr_copy", "ssim_copy")}
pd.DataFrame({k: [np.mean(v)] for k, v in video_metrics.items()}, index=["mean over steps"])

# %% [markdown]
# ## MBOLD on the test goals
# The planner's cost is minus the Q-distance of the final imagined frame: -min(Q1,
# Q2)(s_13, pi(s_13, g), g). Each episode lasts 30 steps from the goal's start state.

# %%
env = make(task)
cem_cfg = CEMConfig(samples=samples, iterations=cem_iterations, elites=elites, horizon=horizon, execute=execute,
                    clip_to_episode=cem_clip_to_episode, executed=cem_executed, refit_std=cem_refit_std,
                    elite_weights=cem_elite_weights, zero_first_action=cem_zero_first_action)
runs = {f"mbold (replan every {execute})": cem_cfg}
if replan_ablation:
    runs["mbold (replan every 13)"] = replace(cem_cfg, execute=13)
outcomes = {label: run_on_goals(task, vid.imagine, qdist.cost, goals, cfg, seed=seed, name="mbold", env=env,
                                limit=eval_goals, gifs=n_gifs if cfg is cem_cfg else 0,
                                gif_dir=f"{results_dir}/gifs/a2_mpc-{task}-s{seed}-mbold")
            for label, cfg in runs.items()}
table = pd.DataFrame({k: {c: v[c] for c in ("success_rate", "n_goals", "mean_final_distance", "seconds_per_plan")}
                      for k, v in outcomes.items()}).T
a3 = results.read_record(results_dir, "a3_environments", task, dataset_seed)
for name, o in a3["controllers"].items():  # the a3 references on the same goals
    ref = summarise(o["per_goal"][:int(table["n_goals"].iloc[0])])
    table.loc[f"{name} (a3)", ["success_rate", "n_goals", "mean_final_distance"]] = [
        ref["success_rate"], ref["n_goals"], ref["mean_final_distance"]]
table

# %% [markdown]
# ## Which stage loses the goals? The planning ladder
# The same CEM on the first `ladder_goals` goals, from the strongest to the weakest
# combination: (i) the true simulator and the true-state cost (the success check's
# own distance): the planner's ceiling; (ii) the true simulator and the learned
# distance: what the distance costs; (iii) the video model and the learned
# distance: MBOLD; (iv) the video model and the pixel cost, Visual Foresight, which
# the b5 notebook runs on the same goals (the tables notebook puts the four side
# by side). A drop from (i) to (ii) is the distance's, from (ii) to (iii) the
# video model's.

# %%
ladder = {}
if ladder_goals:
    true_sim = SimulatorModel(task, render=False)
    ceiling = run_on_goals(task, true_sim.imagine, TrueCost(task), goals, cem_cfg, seed=seed, name="ceiling",
                           env=env, limit=ladder_goals, observe=true_sim.observe)
    sim = SimulatorModel(task)
    sim_q = run_on_goals(task, sim.imagine, qdist.cost, goals, cem_cfg, seed=seed, name="mbold_true_model",
                         env=env, limit=ladder_goals, observe=sim.observe)
    same = outcomes[f"mbold (replan every {execute})"]["per_goal"][:ladder_goals]
    ladder = {"goals": ladder_goals,
              "simulator_true_cost": {**summarise(ceiling["per_goal"]), "per_goal": ceiling["per_goal"]},
              "simulator_learned_distance": {**summarise(sim_q["per_goal"]), "per_goal": sim_q["per_goal"]},
              "video_learned_distance": summarise(same)}
    display(pd.DataFrame({k: {c: v[c] for c in ("success_rate", "n_goals", "mean_final_distance")}
                          for k, v in ladder.items() if k != "goals"}).T)

# %% [markdown]
# ## What these numbers say
# The same comparisons in words, computed from this run.

# %%
main = outcomes[f"mbold (replan every {execute})"]
n = main["n_goals"]
scripted = summarise(a3["controllers"]["scripted"]["per_goal"][:n])
gain = float(np.mean(np.subtract(video_metrics["psnr"], video_metrics["psnr_copy"])))
said = [f"MBOLD reaches {main['success_rate']:.0%} of {n} {task} goals; the scripted controller, which reads "
        f"the true state, {scripted['success_rate']:.0%}.",
        f"The video model's open-loop predictions are {gain:+.1f} dB PSNR against copying the last frame "
        f"(mean over the 13 steps; {video_metrics['psnr'][-1]:.1f} against {video_metrics['psnr_copy'][-1]:.1f} dB "
        f"at the 13th)."]
if replan_ablation:
    r13 = outcomes["mbold (replan every 13)"]["success_rate"]
    said.append(f"Replanning every {execute} steps: {main['success_rate']:.0%}; every 13: {r13:.0%}.")
if ladder:
    said.append(tables.ladder_sentence(task, ladder))
print("\n".join(said))

# %% [markdown]
# ## Beside the paper
# A.2 reports that replanning every 6 steps is slightly better than every 13, and
# the paper's main results have MBOLD reach most reaching goals and beat Visual
# Foresight on pushing and door sliding (see the b5 notebook and the tables
# notebook for the comparison across seeds).

# %%
if record_path:
    results.write_record(
        record_path, success_rate=main["success_rate"], n_goals=main["n_goals"],
        mean_final_distance=main["mean_final_distance"], seconds_per_plan=main["seconds_per_plan"],
        planner=asdict(cem_cfg), runs=outcomes, ladder=ladder, video={"config": asdict(vcfg), "seed": video_seed, "train_seconds": video_seconds,
                              "parameters": sum(p.numel() for p in vid.model.parameters()),
                              "inference_dtype": inference_dtype, "learning_curve": train.curve(vlog, "video/l1"),
                              **video_metrics},
        distance_record=f"a1_distance-{task}-s{seed}", summary=said, figures=figs.saved)
env.close()
