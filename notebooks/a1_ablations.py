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
# # A.1's ablations: without CQL, and with (0, 1) rewards
#
# Two choices of MBOLD's distance that A.1 tests by planning with it: Lagrangian
# CQL (without it, door sliding drops from 58% to 41% in the paper), and the
# rewards (1 per step, 10 at the goal; the alternative 0 per step and 1 at the
# goal gives results within one standard deviation). Each variant is the a1
# record's configuration with one change, trained on the same data, checked with
# A.1's diagnostics, and planned with MBOLD's video model and CEM on the same test
# goals as MBOLD (the a2 record).

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed, and the seed of the MBOLD runs compared with
preset = "smoke"
results_dir = "results/smoke"
record_path = ""  # where the runner wants the record; empty when run by hand
episodes = 20  # dataset episodes, as in the a3 notebook (paper: 10,000)
dataset_seed = 0  # the dataset's seed
n_goals = 5  # test goals, as in the a3 notebook (paper: 100)
eval_goals: int | None = None  # plan on the first eval_goals of them only (None: all), as in a2
goal_seed = 2021  # seed of the test goals
variants = ["no_cql", "rewards_0_1"]  # which ablations to run
eval_pairs = 200  # validation pairs for the Spearman and AUC diagnostics
n_gifs = 1  # episode GIFs per variant
device = "auto"  # auto: CUDA when available

# %%
import numpy as np
import pandas as pd

from mbold import results, tables, train, video
from mbold.data import CollectConfig, collect
from mbold.distances import diagnostics, qfunction
from mbold.envs.testgoals import GoalConfig, load_or_make
from mbold.evaluate import summarise
from mbold.planning import CEMConfig, run_on_goals

CHANGES = {"no_cql": {"cql": False}, "rewards_0_1": {"r_step": 0.0, "r_goal": 1.0}}
unknown = sorted(set(variants) - set(CHANGES))
if unknown or not variants:
    raise ValueError(f"a1_ablations: variants must be some of {sorted(CHANGES)}, got {variants}")
ds = collect(CollectConfig(task=task, episodes=episodes, seed=dataset_seed))
goals = load_or_make(GoalConfig(task=task, n_goals=n_goals, seed=goal_seed))
a1 = results.read_record(results_dir, "a1_distance", task, seed)
a2 = results.read_record(results_dir, "a2_mpc", task, seed)
vid = video.from_record(ds, a2, device=device)
cem_cfg = CEMConfig(**a2["planner"])  # the planner MBOLD used (a2)

# %% [markdown]
# ## Train, check and plan with each variant

# %%
runs = {}
for name in variants:
    cfg = qfunction.QConfig(**{**a1["config"], **CHANGES[name]})
    q, log = qfunction.fit(task, ds, cfg, seed=seed, device=device)
    diag = diagnostics.summary(lambda o, g: q.cost(o, g).cpu().numpy(), ds, "val", n=eval_pairs, p=cfg.p, seed=seed)
    out = run_on_goals(task, vid.imagine, q.cost, goals, cem_cfg, seed=seed, name=f"mbold_{name}", limit=eval_goals,
                       gifs=n_gifs, gif_dir=f"{results_dir}/gifs/a1_ablations-{task}-s{seed}-{name}")
    runs[name] = {**out, "change": CHANGES[name], "diagnostics": diag,
                  "train_seconds": float(log["seconds"].iloc[-1]), "learning_curve": train.curve(log, "critic/bellman")}

# %%
n = runs[variants[0]]["n_goals"]  # every variant plans on the same goals
keys = ("spearman", "auc_future_vs_negative")
mbold = tables.mbold_run(a2)["per_goal"][:n]
rows = {"mbold (a1, a2)": {**summarise(mbold), **{k: a1["diagnostics"][k] for k in keys}}}
rows.update({name: {**summarise(r["per_goal"]), **{k: r["diagnostics"][k] for k in keys}} for name, r in runs.items()})
table = pd.DataFrame(rows).T
base = rows["mbold (a1, a2)"]["success_rate"]
se = float(np.sqrt(max(base * (1 - base), 1.0 / n) / n))  # a rate's binomial standard error on n goals
said = []
if "no_cql" in runs:
    off = rows["no_cql"]["success_rate"]
    said.append(f"Without CQL {off:.0%}, with it {base:.0%} on {n} {task} goals (paper, door sliding: 41% without, "
                f"58% with): CQL " + ("helps here." if base > off else "does not help here."))
if "rewards_0_1" in runs:
    r01 = rows["rewards_0_1"]["success_rate"]
    said.append(f"Rewards (0, 1) {r01:.0%} against (1, 10) {base:.0%} (paper: within one std over seeds); with one "
                f"seed the yardstick is a rate's standard error on {n} goals, {se:.2f}: the difference is "
                + ("within it." if abs(r01 - base) <= se else "larger."))
print("\n".join(said))
table

# %% [markdown]
# ## Beside the paper
# Door sliding: 41% without CQL against 58% with it; the two reward schemes within
# one standard deviation. With one seed the cpu preset can show the direction of
# a difference, not its significance; the tables notebook gathers the seeds.

# %%
if record_path:
    results.write_record(record_path, runs=runs, n_goals=n, summary=said,
                         video_record=f"a2_mpc-{task}-s{seed}", distance_record=f"a1_distance-{task}-s{seed}")
