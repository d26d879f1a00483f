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
# # The study's tables
#
# Every record of a preset, gathered: the main comparison of methods per task
# (mean and standard deviation over seeds, with the number of seeds and goals),
# the ablations, and the diagnostics that explain them, beside the paper's own
# statements where the appendix gives them. Written to
# `results/<preset>/tables/` as CSV and Markdown. The runner executes this
# notebook last; run by hand it shows whatever records exist.

# %% tags=["parameters"]
preset = "smoke"
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand

# %%
import json
from pathlib import Path

from IPython.display import display
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mbold.core import cache
from mbold.study.records import Figures, read_records, write_record
from mbold.report import tables
from mbold.study.manifest import NOTEBOOKS

results_dir = results_dir or f"results/{preset}"
records = [r for r in read_records(results_dir) if r.get("notebook") != "tables"]
out_dir = Path(results_dir) / "tables"
figs = Figures(results_dir, "tables")
all_goals = tables.outcomes(records)
df = tables.on_common_goals(all_goals)  # every method of a task on the same goals
written = []


def save(name: str, frame: pd.DataFrame, md: str) -> None:
    cache.atomic_write_text(out_dir / f"{name}.csv", frame.to_csv())
    cache.atomic_write_text(out_dir / f"{name}.md", md)
    written.extend([f"{name}.csv", f"{name}.md"])


def chart(name: str, fig) -> None:
    """A table's chart beside it: ``tables/<name>.png``."""
    cache.atomic_save_figure(fig, out_dir / f"{name}.png")
    written.append(f"{name}.png")


print(f"{len(records)} records, {df['method'].nunique()} methods, tasks {sorted(df['task'].unique())}")

# %% [markdown]
# ## Main comparison
# Success rate on the fixed test goals: the mean over seeds, ± the std over seeds
# where there are several, the 95% interval over every seed's goals (Wilson's for
# one seed, the bootstrap over goals stratified by seed for several;
# `mbold.analysis.stats.rate`), and seeds x goals per seed: a method of one seed (RIG and
# Dreamer on the cpu preset, whose training is smoke-scale there) says 1 x n. "—" is
# a method that has no record for a task. Every method of a task is scored on the
# same goals, the first n of the 100 test goals where n is the fewest any of them
# was evaluated on; the second table gives each method on all the goals it was
# evaluated on. Below them, MBOLD against each of the others, paired on the goals
# and seeds both ran, with the verdict on "MBOLD beats it" by the rule of Beside the
# paper.

# %%
main = tables.success_table(df[df["group"].isin([tables.MAIN, tables.REFERENCE])])
save("main", main, tables.markdown(main))
print(tables.markdown(main))
main_all = tables.success_table(all_goals[all_goals["group"].isin([tables.MAIN, tables.REFERENCE])])
save("main_all_goals", main_all, tables.markdown(main_all))
print(tables.markdown(main_all))

# %%
fig, ax = plt.subplots(figsize=(9, 4.6))
tables.interval_bars(main, ax, f"{preset} preset: each task's common goals")
fig.tight_layout()
chart("main", fig)
task_names = list(dict.fromkeys(t for t, _ in main.columns))

# %%
def ran(table, task, methods):
    """The methods of ``methods`` with a record for ``task``: (mean, low, high) of each."""
    found = {m: tuple(table.loc[m, (task, s)] for s in ("mean", "low", "high")) for m in methods if m in table.index}
    return {m: v for m, v in found.items() if not np.isnan(v[0])}


def pct(v):
    return f"{v[0]:.0%} [{v[1]:.0%}, {v[2]:.0%}]"


main_methods = list(df.loc[df["group"] == tables.MAIN, "method"].unique())
ahead = tables.versus(all_goals, "MBOLD", main_methods, task_names)
save("main_paired", ahead, tables.frame_markdown(ahead[["task", "method", *tables.CLAIM]], index=False)
     if len(ahead) else "no comparable records yet\n")
display(ahead[["task", "method", *tables.CLAIM]])
said = []
for task in task_names:
    rates = ran(main, task, main_methods)
    if rates:
        order = sorted(rates, key=lambda m: rates[m][0], reverse=True)
        said.append(f"{task}: " + ", ".join(f"{m} {pct(rates[m])}" for m in order) + ".")
if "MBOLD" in main.index and "reach" in task_names and not np.isnan(main.loc["MBOLD", ("reach", "mean")]):
    said.append(f"MBOLD reaches {pct(ran(main, 'reach', ['MBOLD'])['MBOLD'])} of the reaching goals; the paper's "
                "reaches most of them.")
said.append("Which differences hold is judged below (Beside the paper), paired on the goals and seeds both "
            "methods ran.")
print("\n".join(said) or "no main-method records yet")

# %% [markdown]
# ## Ablations
# Other costs with MBOLD's video model and planner (VAE latent distance, temporal
# distance regression), MBOLD's distance trained without CQL or with (0, 1)
# rewards, replanning every 13 steps, acting with a Q-function instead of
# planning, and the planner with the true simulator in place of the video model.
# Each on the goals and seeds it ran (an ablation may run on fewer than the main
# table's; the comparisons below pair each with MBOLD on the goals both ran).

# %%
abl = tables.success_table(df[df["group"].isin([tables.MAIN, tables.ABLATION, tables.DIAGNOSTIC])])
save("ablations", abl, tables.markdown(abl))
print(tables.markdown(abl))

# %% [markdown]
# ## The planning ladder
# Per task, the same CEM on the a2 notebook's ladder goals with, from the top: the
# true simulator and the true-state cost (the planner's ceiling), the true
# simulator and the learned distance, the video model and the learned distance
# (MBOLD), the video model and the pixel cost (Visual Foresight), the true
# simulator and the pixel cost. The rung where success drops most is the stage that
# loses the goals; each rate carries its 95% interval, and the a2 notebook gives
# each stage's loss as a paired difference.

# %%
ladder = tables.ladder_table(records)
save("ladder", ladder, tables.markdown(ladder, "rung") if len(ladder) else "no ladder yet\n")
if len(ladder):
    fig, ax = plt.subplots(figsize=(9, 4.6))
    tables.interval_bars(ladder, ax, f"{preset} preset: the planning ladder on the a2 notebook's ladder goals")
    fig.tight_layout()
    chart("ladder", fig)
ladder

# %% [markdown]
# ## The distance at another scale
# In a preset that trains the distance at another scale than its base (`paper-distance`: the
# appendix's 10,000 episodes and 93,750 updates, its base cpu 3,000 and 8,000), the a1_scale
# notebook plans with it in the ladder's rungs (ii) and (iii) on the base preset's goals, with
# its planner and video model. Per task over its seeds: each rung with the base preset's
# distance and with this preset's, this minus base paired on the same goals and seeds, and for
# rung (ii) the share of the base distance's loss to rung (i) that this scale recovers (with
# its interval, goals resampled); then rung (ii) with the distances kept along the training.

# %%
scale = tables.scale_table(records)
along = tables.scale_along_training(records)
if len(scale):
    save("scale", scale, tables.frame_markdown(scale.set_index(["task", "rung"])))
    save("scale_along_training", along, tables.frame_markdown(along, index=False) if len(along) else "none\n")
    chart("scale", tables.scale_figure(scale, along))
scale

# %% [markdown]
# ## Diagnostics
# For each learned cost, A.1's diagnostics on validation trajectories: Spearman
# correlation with the true number of steps and the AUC of future against k-NN
# negative goals. For the video model, the open-loop PSNR (mean over 13 steps,
# and at the 13th) against copying the last frame, and the planner's seconds per
# replanning step.

# %%
diag = tables.diagnostics_table(records)
if len(diag):
    diag = diag.groupby(["cost", "task"]).mean(numeric_only=True).drop(columns="seed").round(3)
save("diagnostics", diag, tables.frame_markdown(diag) if len(diag) else "no diagnostics yet\n")
diag

# %% [markdown]
# ## Learning curves
# The training loss of every learned model the records keep, per task (the Q-
# functions' Bellman error, the video model's L1, the VAE's loss, the regressions'
# squared errors), against the update; for the Q-distance also its Spearman
# correlation with the true steps on validation pairs along training, which shows
# whether the final networks are a good or a bad moment of training.

# %%
curves = tables.learning_curves(records)
if len(curves):
    present = set(curves["model"])
    models = [m for m in tables.CURVE_MODELS if m in present] + sorted(present - set(tables.CURVE_MODELS))
    ncol = min(4, len(models))
    nrow = -(-len(models) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.8 * nrow), squeeze=False)
    for ax, model in zip(axes.ravel(), models):
        m = curves[curves["model"] == model]
        for (task, seed), c in m.groupby(["task", "seed"]):
            ax.plot(c["update"], c["value"], ".-" if len(c) < 20 else "-", label=f"{task} s{seed}")
        metric = m["metric"].iloc[0]
        ax.set(title=model, xlabel="update", ylabel=metric, yscale="linear" if metric.startswith("diag/") else "log")
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(models):]:
        ax.axis("off")
    fig.tight_layout()
    figs.save(fig, "learning-curves")
else:
    print("no learning curves in these records")

# %% [markdown]
# ## Wall time
# Minutes each stage took on this preset (the record's wall time: a run's whole
# notebook, training included unless its models came from the results or the
# cache, in the invocation that finished it), summed over seeds. With parallel jobs
# the stages overlap, so the study's own wall time, from the runner's log, is less
# than their sum. Below it, what each notebook's runs cost in all, per kind of
# machine they ran on: every invocation a run took since its previous finish (a run
# stopped by a bound and continued elsewhere counts each part where it ran), in
# wall hours and core-hours.

# %%
wall = tables.wall_times(records, order=NOTEBOOKS).round(1)
runner_log = Path(results_dir) / "runner.json"
logged = json.loads(runner_log.read_text()) if runner_log.exists() else {"invocations": []}
study_time = tables.runner_time(logged, [*records, {"notebook": "tables"}]) if logged["invocations"] else None
cost = tables.run_times(logged, records, order=NOTEBOOKS)
text = tables.frame_markdown(wall, digits=1) if len(wall) else "no records yet\n"
if len(cost):
    text += ("\nWhat the runs of these records cost, per kind of machine (from `runner.json`):\n\n"
             + tables.frame_markdown(cost, index=False, digits=2))
if study_time:
    old = study_time["superseded"]
    spent = (f"The records were made in {study_time['invocations']} invocation(s) of the runner, "
             f"{study_time['minutes'] / 60:.1f} h of wall time, {' or '.join(map(str, study_time['jobs']))} job(s) "
             f"at a time" + (f"; {old['invocations']} other invocation(s) ({old['minutes'] / 60:.1f} h) made "
                             f"records since made again, or were interrupted before any run they ran finished"
                             if old["invocations"] else "") + ".")
    said.append(spent)
    print(spent)
    text += "\n" + spent + "\n"
played = tables.goals_played_on(records)
if played:  # a run's goals are one run's, wherever each was played
    said.append(f"The goals were played on {played}.")
    print(said[-1])
    text += "\n" + said[-1] + "\n"
save("wall_times", wall, text)
display(wall, cost)

# %% [markdown]
# ## Beside the paper
# The appendix states outcomes in numbers or words; each is judged on the goals and
# seeds both methods ran, from the paired difference's 95% interval
# (`mbold.analysis.stats`): *holds* where it lies on the paper's side of zero (and does not
# exclude the paper's own effect where the paper gives one), *does not hold* where
# it lies on the other side or below the paper's effect, *inconclusive* otherwise,
# with about how many goals per seed would decide it. "The same" holds where the
# interval lies within ±0.1.

# %%
paper = tables.paper_claims(all_goals)  # the statements: mbold.report.tables.paper_statements
if len(paper):
    holds = int((paper["verdict"] == "holds").sum())
    print(f"{holds} of the {len(paper)} statements that these records can test hold.")
save("paper", paper, tables.frame_markdown(paper[tables.CLAIM], index=False) if len(paper)
     else "no comparable records yet\n")
paper[tables.CLAIM]

# %% [markdown]
# The statements at a glance: MBOLD against each method of the main table (above),
# then the appendix's own statements (those not among the first), each paired
# difference with its 95% interval coloured by its verdict, the paper's own effect
# where it gives one.

# %%
pairs = ["a", "b", "task"]
judged = pd.concat([ahead, paper[~paper.set_index(pairs).index.isin(ahead.set_index(pairs).index)]],
                   ignore_index=True)  # a statement of both lists once
if len(judged):
    chart("statements", tables.statements_figure(judged, f"{preset} preset: the paper's statements judged"))

# %% [markdown]
# ## What the base preset would cost
# For a preset derived from another (`paper-dry` from `paper`: the same model and
# batch sizes, the long counts cut), each learner's seconds per update times the
# base preset's updates, and each run's other work scaled by the base preset's
# episodes or goals, on the machine that ran these records (`mbold.report.tables.projection`).

# %%
from mbold.study.session import ROOT
from mbold.study.presets import Presets

base = Presets(ROOT).base(preset)
if base:
    per_learner, per_notebook = tables.projection(records, ROOT, preset)
    where = tables.machines([r for r in records if "resources" in r])
    save("projection", per_notebook, f"Projected on {where}, per notebook:\n\n"
         + tables.frame_markdown(per_notebook, index=False, digits=2))
    save("projection_learners", per_learner, f"Projected on {where}, per learner trained:\n\n"
         + tables.frame_markdown(per_learner, index=False, digits=4))
    said.append(f"The {base} preset would take about {per_notebook[f'{base} hours'].iloc[-1]:.0f} h "
                f"on {where}, one run at a time.")
    print(said[-1])
    display(per_notebook)
    display(per_learner)

# %%
if record_path:
    write_record(record_path, records=len(records), tables=written, figures=figs.saved,
                         claims=paper.astype(object).where(paper.notna(), None).to_dict(orient="records"), summary=said,
                         study_time=study_time)

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.study.manifest import Notebook

STUDY = Notebook(  # runs once per preset, after every other run, and reads every record
    reads=(), evaluation=(), shared=(), device=False, study_wide=True,
    record={"records": int, "tables": list, "figures": list, "claims": list, "study_time": dict, "summary": list})
