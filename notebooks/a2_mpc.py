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
# MBOLD on the task's fixed test goals (all 100, or the first `eval_goals`), with
# the replanning ablation of A.2 and a ladder of planners that tells which stage
# loses the goals (on the seeds of `diagnostic_seeds`: the others plan MBOLD only).

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # the Q-distance's training seed (a1 notebook) and the planner's
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, goals planned for, device
video_model: dict | None = None  # the video model (mbold.planning.video.VideoConfig)
planner: dict | None = None  # CEM (mbold.planning.cem.CEMConfig: Table 3)
evaluation: dict | None = None  # video metrics, replanning ablation, ladder, GIFs (mbold.study.manifest.Evaluation)

# %%
from dataclasses import asdict, replace

import matplotlib.pyplot as plt
from IPython.display import display
import numpy as np
import pandas as pd

from mbold.learning import train
from mbold.planning import video
from mbold.distances import qfunction
from mbold.envs import make
from mbold.evaluate import summarise
from mbold.study.session import Session
from mbold.planning.cem import SimulatorModel, TrueCost, pixel_cost, ranking_agreement, run_on_goals

nb = Session("a2_mpc", task, seed, preset, results_dir, record_path, study=study, video_model=video_model,
             planner=planner, evaluation=evaluation)
figs, ds, goals, ev = nb.figs, nb.dataset, nb.goals, nb.evaluation
a1 = nb.read("a1_distance")
qdist, _ = qfunction.fit(task, ds, qfunction.QConfig(**a1["config"]), seed=seed)
vcfg = nb.config("video_model")
video_seed = 0  # one video model per task, shared by the seeds and by every cost that plans with it
vid, vlog = video.fit(ds, vcfg, seed=video_seed)
if seed != video_seed:  # the run of seed video_seed trained it first and planned with it
    video.check_shared(vid, nb.read("a2_mpc", seed=video_seed))
video_seconds = float(vlog["seconds"].iloc[-1])
inference_dtype = str(vid.inference_dtype).removeprefix("torch.")  # what the planner imagines in
print(f"video model: {sum(p.numel() for p in vid.model.parameters()):,} parameters, "
      f"{vcfg.iterations} updates in {video_seconds:.0f} s on {vid.device}; the planner imagines in {inference_dtype}")

# %% [markdown]
# ## The video model
# Its training loss beside its closed-loop validation loss (every frame predicted
# from its own previous predictions, as the planner imagines: the training loss
# mixes in true frames while scheduled sampling lasts), then per predicted step the
# PSNR and SSIM of its open-loop predictions on validation windows, against
# copying the last real frame: a model that learned the dynamics beats the copy,
# most of all where things move.

# %%
pred = video.evaluate_prediction(vid, ds, "val", n=ev.video_eval_windows, seed=seed)
fig, axes = plt.subplots(1, 3, figsize=(15, 3.2))
axes[0].plot(vlog["update"], vlog["video/l1"], label="training (scheduled sampling)")
if "val/l1" in vlog:
    val = vlog[vlog["val/l1"].notna()]
    axes[0].plot(val["update"], val["val/l1"], "o-", label="validation, closed loop")
axes[0].set(title="L1 loss", xlabel="update", yscale="log"); axes[0].legend()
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
# ## Does the model rank plans as the simulator does?
# Pixel metrics are not what planning needs: CEM only asks which of its samples is
# best. From `ranking_starts` validation start states, the 200 sequences CEM's first
# iteration draws go through the video model and through the true simulator; per
# cost, the rank correlation (Spearman) of the costs of the imagined against the
# real final frames, and how often the model's best sequence is among the
# simulator's best `elites` (10 of 200 in Table 3: 5% by chance). This is the
# question between rungs (ii) and (iii) of the ladder below.

# %%
diagnoses = ev.diagnoses(seed)  # this seed also runs the ranking, the replanning ablation and the ladder
ranking = {}
if ev.ranking_starts and diagnoses:
    ranking = ranking_agreement(task, vid.imagine, {"learned distance": qdist.cost, "pixel cost": pixel_cost}, ds,
                                nb.config("planner"), starts=ev.ranking_starts, seed=seed)
    display(pd.DataFrame({k: {"mean Spearman": v["mean_spearman"], "best among the simulator's elites": v["best_in_top_rate"],
                              "start states": v["starts"]} for k, v in ranking.items()}).T)

# %% [markdown]
# ## MBOLD on the test goals
# The planner's cost is minus the Q-distance of the final imagined frame: -min(Q1,
# Q2)(s_13, pi(s_13, g), g). Each episode lasts 30 steps from the goal's start state.

# %%
env = make(task)
cem_cfg = nb.config("planner")
execute = cem_cfg.execute
runs = {"mbold": cem_cfg}  # replanning as the planner's settings say
if ev.replan_ablation and diagnoses and execute != 13:
    runs["replan_13"] = replace(cem_cfg, execute=13)  # A.2's ablation
outcomes = {label: run_on_goals(task, vid.imagine, qdist.cost, goals, cfg, seed=seed, name="mbold", env=env,
                                limit=nb.eval_goals if cfg is cem_cfg else ev.replan_goals or nb.eval_goals,
                                gifs=ev.n_gifs if cfg is cem_cfg else 0, gif_dir=nb.gif_dir("-mbold"),
                                resume=nb.progress(f"mbold-execute{cfg.execute}"))
            for label, cfg in runs.items()}
table = pd.DataFrame({k: {c: v[c] for c in ("success_rate", "n_goals", "mean_final_distance", "seconds_per_plan")}
                      for k, v in outcomes.items()}).T
a3 = nb.read("a3_environments", seed=nb.config("dataset").seed)  # a3 runs once per dataset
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
# the b5 notebook runs on the same goals; (v) the true simulator and the pixel
# cost: both costs with both models (the tables notebook puts the five side by
# side). A drop from (i) to (ii) is the distance's, from (ii) to (iii) the video
# model's; (ii) against (v) says what the learned distance gains over pixels with a
# perfect model, (iii) against (iv) what is left of that with ours.

# %%
ladder = {}
ladder_goals = ev.ladder_goals if diagnoses else 0
if ladder_goals:
    true_sim = SimulatorModel(task, render=False)
    ceiling = run_on_goals(task, true_sim.imagine, TrueCost(task), goals, cem_cfg, seed=seed, name="ceiling",
                           env=env, limit=ladder_goals, observe=true_sim.observe, resume=nb.progress("ceiling"))
    sim = SimulatorModel(task)
    sim_q = run_on_goals(task, sim.imagine, qdist.cost, goals, cem_cfg, seed=seed, name="mbold_true_model",
                         env=env, limit=ladder_goals, observe=sim.observe, resume=nb.progress("mbold_true_model"))
    sim_px = run_on_goals(task, sim.imagine, pixel_cost, goals, cem_cfg, seed=seed, name="pixel_true_model",
                          env=env, limit=ladder_goals, observe=sim.observe, resume=nb.progress("pixel_true_model"))
    same = outcomes["mbold"]["per_goal"][:ladder_goals]
    ladder = {"goals": ladder_goals,
              "simulator_true_cost": {**summarise(ceiling["per_goal"]), "per_goal": ceiling["per_goal"]},
              "simulator_learned_distance": {**summarise(sim_q["per_goal"]), "per_goal": sim_q["per_goal"]},
              "simulator_pixel_cost": {**summarise(sim_px["per_goal"]), "per_goal": sim_px["per_goal"]},
              "video_learned_distance": {**summarise(same), "per_goal": same}}
    display(pd.DataFrame({k: {c: v[c] for c in ("success_rate", "n_goals", "mean_final_distance")}
                          for k, v in ladder.items() if k != "goals"}).T)

# %% [markdown]
# ## Beside the paper
# A.2 reports that replanning every 6 steps is slightly better than every 13, and
# the paper's main results have MBOLD reach most reaching goals and beat Visual
# Foresight on pushing and door sliding (see the b5 notebook and the tables
# notebook for the comparison across seeds). The run's record, then what its
# numbers say in words (`mbold.analysis.findings`, which the website's findings
# page renders from the same record).

# %%
main = outcomes["mbold"]
record = nb.close(success_rate=main["success_rate"], n_goals=main["n_goals"],
                  mean_final_distance=main["mean_final_distance"], seconds_per_plan=main["seconds_per_plan"],
                  planner=asdict(cem_cfg), runs=outcomes, ladder=ladder,
                  video={"config": asdict(vcfg), "seed": video_seed, "digest": video.digest(vid),
                         "train_seconds": video_seconds, "parameters": sum(p.numel() for p in vid.model.parameters()),
                         "inference_dtype": inference_dtype, "learning_curve": train.curve(vlog, "video/l1"),
                         "validation_curve": train.curve(vlog, "val/l1") if "val/l1" in vlog else None,
                         "ranking": ranking, **video_metrics},
                  distance_record=f"a1_distance-{task}-s{seed}")
env.close()
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import compare, findings
from mbold.study.manifest import ABLATION, DIAGNOSTIC, MAIN, PLANS, Notebook
from mbold.study.schema import NUMBER, OUTCOME


def said(task: str, r: dict, up: dict) -> list[str]:
    """The sentences that judge a run of this notebook, from its record and those it read."""
    main, v = r["runs"]["mbold"], r["video"]
    n, rows = main["n_goals"], main["per_goal"]
    scripted = up["a3_environments"]["controllers"]["scripted"]["per_goal"][:n]
    gain = sum(a - b for a, b in zip(v["psnr"], v["psnr_copy"])) / len(v["psnr"])
    out = [f"MBOLD reaches {compare.rate(rows)} of {n} {task} goals; the scripted controller, which reads the true "
           f"state, {compare.rate(scripted)}.",
           f"The video model's open-loop predictions are {gain:+.1f} dB PSNR against copying the last frame (mean "
           f"over the 13 steps; {v['psnr'][-1]:.1f} against {v['psnr_copy'][-1]:.1f} dB at the 13th)."]
    if v.get("ranking"):
        q, px = v["ranking"]["learned distance"], v["ranking"]["pixel cost"]
        out.append(f"On {q['starts']} validation start states the model ranks CEM's samples as the simulator does "
                   f"with a rank correlation of {q['mean_spearman']:.2f} under the learned distance "
                   f"({px['mean_spearman']:.2f} under the pixel cost); its best sequence is among the simulator's "
                   f"best {q['top']} in {q['best_in_top_rate']:.0%} of them ({px['best_in_top_rate']:.0%}).")
    if "replan_13" in r["runs"]:
        execute, r13 = r["planner"]["execute"], r["runs"]["replan_13"]["per_goal"]
        out.append(f"Replanning every {execute} steps: {compare.rate(rows)}; every 13: {compare.rate(r13)}. "
                   + compare.judged(f"replanning every {execute} steps beats every 13", str(execute), "13",
                                    compare.paired(rows, r13)))
    if r.get("ladder"):
        out.append(compare.ladder_sentence(task, r["ladder"]))
    return out


STUDY = Notebook(
    reads=("a3_environments", "a1_distance"),
    settings={"video_model": "mbold.planning.video:VideoConfig", "planner": "mbold.planning.cem:CEMConfig",
              "evaluation": "mbold.study.manifest:PlanningEvaluation"},
    evaluation=("video_eval_windows", "ranking_starts", "replan_ablation", "replan_goals", "ladder_goals",
                "diagnostic_seeds", "n_gifs"), shared=PLANS,
    outcomes={"MBOLD": ("runs.mbold", MAIN), "MBOLD, replan every 13": ("runs.replan_13", ABLATION),
              "true simulator, true-state cost (the planner's ceiling)": ("ladder.simulator_true_cost", DIAGNOSTIC),
              "MBOLD, true simulator as model": ("ladder.simulator_learned_distance", DIAGNOSTIC),
              "Visual Foresight, true simulator as model": ("ladder.simulator_pixel_cost", DIAGNOSTIC)},
    curves={"video model": "video.learning_curve", "video model, closed-loop validation": "video.validation_curve"},
    video="video",
    record={**OUTCOME, "seconds_per_plan": NUMBER, "planner": dict, "runs": dict, "ladder": dict, "video": dict,
            "distance_record": str},
    said=said)
