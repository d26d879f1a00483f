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
# # A.1 at another scale: how much of the planning gap is the distance's scale?
#
# A preset that derives from another (`base` in its `study.yaml`: `paper-distance` from `cpu`)
# trains the Q-distance at another scale (the appendix's 10,000 episodes and 93,750 updates
# where the cpu preset has 3,000 and 8,000) and keeps the rest of the base preset: its test
# goals, its planner and its video model. This notebook plans with this preset's distance (its
# a1 run) in the two rungs of the a2 ladder that use a learned distance: (ii) the true simulator
# as the model, where the distance alone decides, and (iii) the base preset's own video model,
# which is MBOLD. Beside them, from the base preset's records on the same goals and with the
# same planner seed: the same rungs with the base preset's distance, and rung (i), the planner's
# ceiling (the true simulator and the true-state cost). Where the base preset ran no ladder for
# this seed, this notebook plans rungs (i) and (ii) with the base preset's distance itself. On the
# seeds of `diagnostic_seeds`, rung (ii) also with each distance the a1 run kept along its
# training (`keep_at`): the one at the base preset's own count of updates, trained on this
# preset's data, tells the data's share of the difference from the updates'.

# %% tags=["parameters"]
task = "push"  # reach, push or door
seed = 0  # the Q-distance's training seed (a1) and the planner's
preset = "paper-distance"  # a preset with a base
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): the dataset, the test goals, goals planned for
evaluation: dict | None = None  # the seeds that also plan with the distances kept along training

# %%
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from mbold.distances import diagnostics, qfunction
from mbold.envs import make
from mbold.evaluate import summarise
from mbold.planning import video
from mbold.planning.cem import CEMConfig, SimulatorModel, TrueCost, ceiling_path, run_on_goals
from mbold.study.session import Session

nb = Session("a1_scale", task, seed, preset, results_dir, record_path, study=study, evaluation=evaluation)
figs, goals, ev = nb.figs, nb.goals, nb.evaluation
a1 = nb.read("a1_distance")  # this preset's distance
base_a1, base_a2 = nb.read("a1_distance", base=True), nb.read("a2_mpc", base=True)
cfg = qfunction.QConfig(**a1["config"])
distance, _ = qfunction.fit(task, nb.dataset, cfg, seed=seed)  # the model a1 kept: read, not trained
cem_cfg = CEMConfig(**base_a2["planner"])
with nb.base_models():  # the base preset's distance and video model, read as its a1 and a2 kept them
    base_distance, _ = qfunction.fit(task, nb.dataset_of(base_a1), qfunction.QConfig(**base_a1["config"]), seed=seed)
    vid = video.from_record(nb.dataset_of(base_a2), base_a2)
env = make(task)
sim = SimulatorModel(task)


def plan(imagine, cost, name: str, observe=None) -> dict:
    """CEM as the base preset's a2 ran it (its planner, this seed) on the goals the study plans for."""
    out = run_on_goals(task, imagine, cost, goals, cem_cfg, seed=seed, name=name, env=env, limit=nb.eval_goals,
                       observe=observe, resume=nb.progress(name))
    return {**summarise(out["per_goal"]), "seconds": out["seconds"], "per_goal": out["per_goal"]}


print(f"{task} seed {seed}: the distance of {a1['iterations']:,} updates on {a1['dataset']['episodes']:,} episodes "
      f"against the base preset's {base_a1['iterations']:,} on {base_a1['dataset']['episodes']:,}")

# %% [markdown]
# ## The rungs with this preset's distance

# %%
ours = {"simulator_learned_distance": plan(sim.imagine, distance.cost, "simulator_learned_distance", sim.observe),
        "video_learned_distance": plan(vid.imagine, distance.cost, "video_learned_distance")}

# %% [markdown]
# ## The same rungs with the base preset's distance
# From its a2 record where it ran the ladder for this seed (its MBOLD run is rung (iii) on every
# seed); else planned here, with the base preset's distance as its a1 kept it.

# %%
ladder = base_a2.get("ladder") or {}
base = {"video_learned_distance": base_a2["runs"]["mbold"]}
if "simulator_learned_distance" in ladder and "simulator_true_cost" in ladder:
    base.update({k: ladder[k] for k in ("simulator_learned_distance", "simulator_true_cost")})
    planned_here = []
else:
    true_sim = SimulatorModel(task, render=False)
    base["simulator_true_cost"] = plan(true_sim.imagine, TrueCost(task), "simulator_true_cost", true_sim.observe)
    base["simulator_learned_distance"] = plan(sim.imagine, base_distance.cost, "base_simulator_learned_distance",
                                              sim.observe)
    planned_here = ["simulator_true_cost", "simulator_learned_distance"]

# %% [markdown]
# ## Rung (ii) along the training
# Each distance the a1 run kept on its way (`keep_at`), with the true simulator, on the seeds of
# `diagnostic_seeds`, beside its validation Spearman from the a1 run's log.

# %%
curve = (a1.get("diagnostics_curve") or {}).get("spearman") or {"update": [], "value": []}
spearman_at = dict(zip(curve["update"], curve["value"]))  # the a1 log's validation Spearman, by update
along = {}
if ev.diagnoses(seed):
    for k in cfg.keep_at or ():
        kept, _ = qfunction.fit(task, nb.dataset, cfg.at(k), seed=seed)
        along[str(k)] = {**plan(sim.imagine, kept.cost, f"simulator_learned_distance_at_{k}", sim.observe),
                         "spearman": spearman_at.get(k)}

# %% [markdown]
# ## What the distance says along the ceiling's path
# On the first `path_goals` goals that the planner's ceiling reaches and this preset's distance
# misses with the true simulator as the model, the ceiling's episode again (the same samples:
# the planner draws them from its seed and the goal's index) and, at each of its real frames,
# the steps to the goal each distance predicts: a distance that planning can follow falls
# along a path that ends at the goal (its rank correlation with the steps left to the end of
# the episode near 1) and says "near" at the path's end.

# %%
reached = {r["goal"] for r in base["simulator_true_cost"]["per_goal"] if r["success"]}
missed = [r["goal"] for r in ours["simulator_learned_distance"]["per_goal"] if not r["success"] and r["goal"] in reached]
paths = []
for i in missed[:ev.path_goals]:
    path = ceiling_path(task, goals, i, cem_cfg, seed=seed, env=env)
    entry = {"goal": i, "ceiling_success": path["success"]}
    for name, d in (("ours", distance), ("base", base_distance)):
        g = d.cfg
        said = qfunction.steps(d.q_value(path["frames"], path["goal_image"]).cpu().numpy(), g.gamma, g.r_step, g.r_goal)
        entry[name] = {"steps": [float(min(x, 1e3)) for x in said],
                       "spearman_with_steps_left": diagnostics.rank_correlation(
                           np.arange(len(said))[::-1], np.minimum(said, 1e3))}
    paths.append(entry)
if paths:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2), sharey=True)
    for ax, name in zip(axes, ("ours", "base")):
        for e in paths:
            ax.plot(np.minimum(e[name]["steps"], 40), alpha=0.6)
        ax.set(xlabel="step of the ceiling's episode", title=f"{'this preset' if name == 'ours' else 'base preset'}'s "
                                                           f"distance along the ceiling's path")
    axes[0].set_ylabel("predicted steps to the goal (capped at 40)")
    fig.tight_layout()
    figs.save(fig, "along-ceiling-path")
    display(pd.DataFrame({e["goal"]: {"ceiling reached it again": e["ceiling_success"],
                                      **{f"{n}: Spearman with steps left": e[n]["spearman_with_steps_left"]
                                         for n in ("ours", "base")},
                                      **{f"{n}: steps predicted at the end": e[n]["steps"][-1] for n in ("ours", "base")}}
                          for e in paths}).T)

# %%
rungs = ("simulator_true_cost", "simulator_learned_distance", "video_learned_distance")
labels = {"simulator_true_cost": "(i) true simulator, true-state cost",
          "simulator_learned_distance": "(ii) true simulator, learned distance",
          "video_learned_distance": "(iii) video model, learned distance (MBOLD)"}
table = pd.DataFrame({**{f"{labels[k]}, base distance": summarise(base[k]["per_goal"]) for k in rungs},
                      **{f"{labels[k]}, this preset's": summarise(ours[k]["per_goal"]) for k in rungs[1:]},
                      **{f"(ii) at update {k}": summarise(v["per_goal"]) for k, v in along.items()}}).T
display(table[["success_rate", "n_goals", "mean_final_distance"]])
fig, ax = plt.subplots(figsize=(7, 3.2))
ax.bar([i - 0.2 for i in range(3)], [summarise(base[k]["per_goal"])["success_rate"] for k in rungs], 0.4,
       label=f"base preset's distance ({base_a1['iterations']:,} updates, {base_a1['dataset']['episodes']:,} episodes)")
ax.bar([i + 0.2 for i in range(1, 3)], [summarise(ours[k]["per_goal"])["success_rate"] for k in rungs[1:]], 0.4,
       label=f"this preset's ({a1['iterations']:,} updates, {a1['dataset']['episodes']:,} episodes)")
ax.set_xticks(range(3), ["(i) ceiling", "(ii) true simulator", "(iii) video model"])
ax.set(ylabel="success rate", ylim=(0, 1), title=f"{task}, seed {seed}")
ax.legend(fontsize=7)
fig.tight_layout()
figs.save(fig, "rungs")

# %%
record = nb.close(n_goals=ours["simulator_learned_distance"]["n_goals"], planner=asdict(cem_cfg), rungs=ours,
                  base_rungs=base, base_planned_here=planned_here, along_training=along, along_ceiling_path=paths,
                  distances={name: {"iterations": r["iterations"], "episodes": r["dataset"]["episodes"],
                                    "spearman": r["diagnostics"]["spearman"],
                                    "auc_future_vs_negative": r["diagnostics"]["auc_future_vs_negative"]}
                             for name, r in (("ours", a1), ("base", base_a1))},
                  distance_record=f"a1_distance-{task}-s{seed}")
env.close()
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
import numpy as np

from mbold.analysis import compare
from mbold.study.manifest import DIAGNOSTIC, PLANS, Notebook


def said(task: str, r: dict, up: dict) -> list[str]:
    """The sentences that judge a run of this notebook, from its record."""
    ours, base, d = r["rungs"], r["base_rungs"], r["distances"]
    scale = (f"the distance of {d['ours']['iterations']:,} updates on {d['ours']['episodes']:,} episodes",
             f"that of {d['base']['iterations']:,} on {d['base']['episodes']:,}")
    out = []
    for rung, model in (("simulator_learned_distance", "the true simulator"), ("video_learned_distance",
                                                                                 "the video model")):
        a, b = ours[rung]["per_goal"], base[rung]["per_goal"]
        out.append(f"With {model} as the model, {scale[0]} reaches {compare.rate(a)} of the {task} goals, {scale[1]} "
                   f"{compare.rate(b)}: " + compare.difference("this", "base", compare.paired(a, b)) + ".")
    ceiling = compare.paired(base["simulator_true_cost"]["per_goal"], base["simulator_learned_distance"]["per_goal"])
    gained = compare.paired(ours["simulator_learned_distance"]["per_goal"],
                            base["simulator_learned_distance"]["per_goal"])
    if ceiling["difference"] > 0:
        out.append(f"Of the {ceiling['difference']:.2f} of the goals the base preset's distance loses to the "
                   f"planner's ceiling with the true simulator, this scale recovers "
                   f"{gained['difference'] / ceiling['difference']:.0%} on this seed.")
    for k, v in r["along_training"].items():
        out.append(f"At update {int(k):,}, rung (ii) reaches {compare.rate(v['per_goal'])}.")
    paths = r["along_ceiling_path"]
    if paths:
        rho = [e["ours"]["spearman_with_steps_left"] for e in paths if e["ours"]["spearman_with_steps_left"] is not None]
        out.append(f"Along the ceiling's path on {len(paths)} goals it reaches and this preset's distance misses, "
                   f"that distance's predicted steps follow the steps left with a median rank correlation of "
                   f"{float(np.median(rho)) if rho else float('nan'):.2f}, and at the path's end it says "
                   f"{float(np.median([e['ours']['steps'][-1] for e in paths])):.1f} steps (median).")
    return out


STUDY = Notebook(
    reads=("a1_distance",), base_reads=("a1_distance", "a2_mpc"),
    settings={"evaluation": "mbold.study.manifest:PlanningEvaluation"}, evaluation=("diagnostic_seeds", "path_goals"),
    shared=PLANS, reads_data=False, everywhere=False,
    outcomes={"MBOLD, this preset's distance": ("rungs.video_learned_distance", DIAGNOSTIC),
              "MBOLD, this preset's distance, true simulator as model": ("rungs.simulator_learned_distance",
                                                                         DIAGNOSTIC)},
    record={"n_goals": int, "planner": dict, "rungs": dict, "base_rungs": dict, "base_planned_here": list,
            "along_training": dict, "along_ceiling_path": list, "distances": dict, "distance_record": str},
    said=said)
