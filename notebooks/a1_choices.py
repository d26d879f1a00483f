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
# # A.1's distance, the release's choices turned: what keeps it from the planner's ceiling?
#
# With the true simulator as the model (the a2 ladder's rung (ii)) the learned distance alone
# decides what CEM reaches, and it reaches fewer of pushing's and door sliding's goals than the
# true-state cost does (rung (i)); the appendix's scale (`a1_scale`) does not close that gap.
# This notebook turns, one at a time, the choices of the authors' release that the study's
# distance follows where A.1 is silent (`mbold.distances.choices`: the k-NN negative goals,
# the CQL gap's form and so the slack it allows, and A.1's other reward scheme), trains each
# variant at the base preset's scale on its data (the cpu preset's 8,000 updates on 3,000
# episodes, all else its a1 config), checks it with A.1's diagnostics and plans with it in rung
# (ii) on the goals and with the planner and seed of the base preset's ladder: each variant's
# difference from the base distance is paired on the same goals, and set beside the base
# distance's loss to rung (i).

# %% tags=["parameters"]
task = "push"  # push or door (reaching has no k-NN negatives to turn)
seed = 0  # the variants' training seed and the planner's: a seed the base preset's a2 ladder ran
preset = "paper-distance"  # a preset with a base
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): the test goals, goals planned for
choices: dict | None = None  # which choices to turn (mbold.distances.choices.Choices)
evaluation: dict | None = None  # validation pairs for A.1's diagnostics

# %%
from dataclasses import asdict

import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from mbold.analysis import compare, stats
from mbold.distances import diagnostics, qfunction
from mbold.distances.choices import CHOICES
from mbold.envs import make
from mbold.evaluate import summarise
from mbold.learning import train
from mbold.planning.cem import CEMConfig, SimulatorModel, run_on_goals
from mbold.study.machine import path_of
from mbold.study.session import Session

nb = Session("a1_choices", task, seed, preset, results_dir, record_path, study=study, choices=choices,
             evaluation=evaluation)
base_a1, base_a2 = nb.read("a1_distance", base=True), nb.read("a2_mpc", base=True)
ladder = base_a2.get("ladder") or {}
if "simulator_learned_distance" not in ladder:
    raise ValueError(f"a1_choices: the base preset's a2_mpc-{task}-s{seed} ran no ladder (its "
                     f"evaluation.diagnostic_seeds); run a1_choices on a seed it did (this notebook's seeds)")
configs = nb.config("choices").configs(base_a1["config"], task)  # a variant that changes nothing stops here
goals_n = len(ladder["simulator_learned_distance"]["per_goal"])
n = min(goals_n, nb.eval_goals or goals_n)
base = {k: ladder[k]["per_goal"][:n] for k in ("simulator_true_cost", "simulator_learned_distance")}
cem_cfg = CEMConfig(**base_a2["planner"])
ds = nb.dataset_of(base_a1)  # the base preset's data: the variants train at its scale
env, sim = make(task), SimulatorModel(task)
print(f"{task} seed {seed}: {len(configs)} variants of the distance of {base_a1['iterations']:,} updates on "
      f"{base_a1['dataset']['episodes']:,} episodes, each planned on {n} goals with the true simulator")

# %% [markdown]
# ## Train, check and plan with each variant

# %%
runs = {}
for name, cfg in configs.items():
    q, log = qfunction.fit(task, ds, cfg, seed=seed)
    diag = diagnostics.summary(lambda o, g: q.cost(o, g).cpu().numpy(), ds, "val", n=nb.evaluation.eval_pairs,
                               p=cfg.p, seed=seed)
    out = run_on_goals(task, sim.imagine, q.cost, nb.goals, cem_cfg, seed=seed, name=f"simulator_{name}", env=env,
                       limit=n, observe=sim.observe, resume=nb.progress(f"simulator_{name}"))
    runs[name] = {**summarise(out["per_goal"]), "per_goal": out["per_goal"], "seconds": out["seconds"],
                  "change": CHOICES[name], "diagnostics": diag, "train_seconds": float(log["seconds"].iloc[-1]),
                  "learning_curve": train.curve(log, "critic/bellman")}

# %% [markdown]
# ## Each variant beside the base distance and the ceiling
# Rung (ii) of each variant, the base distance's and rung (i) on the same goals; each variant
# minus the base distance, paired on the goals (`compare.paired`); the goals the ceiling
# reaches that the base distance misses, of which each variant reaches how many (and how many
# of those the base distance reaches it loses); and how many goals the variant played on
# another compute path than the base distance's row (seed 0's cpu ladder: bfloat16).

# %%
reached = {r["goal"] for r in base["simulator_true_cost"] if r["success"]}
base_hit = {r["goal"] for r in base["simulator_learned_distance"] if r["success"]}
keys = ("spearman", "auc_future_vs_negative")
rows = {"(i) true-state cost": {**summarise(base["simulator_true_cost"])},
        "(ii) base distance": {**summarise(base["simulator_learned_distance"]),
                               **{k: base_a1["diagnostics"][k] for k in keys}}}
for name, r in runs.items():
    hit = {g["goal"] for g in r["per_goal"] if g["success"]}
    p = compare.paired(r["per_goal"], base["simulator_learned_distance"])
    rows[f"(ii) {name}"] = {**summarise(r["per_goal"]), **{k: r["diagnostics"][k] for k in keys},
                            "minus base": p["difference"], "low": p["low"], "high": p["high"], "p": p["p"],
                            "ceiling's goals the base misses, reached": len((reached - base_hit) & hit),
                            "goals the base reaches, missed": len(base_hit - hit),
                            "goals on two paths": sum(path_of(a.get("machine", "")) != path_of(b.get("machine", ""))
                                                      for a, b in zip(r["per_goal"],
                                                                      base["simulator_learned_distance"]))}
table = pd.DataFrame(rows).T
display(table)

fig, ax = plt.subplots(figsize=(7, 3.2))
bars = {"(i) true-state cost": base["simulator_true_cost"], "(ii) base distance": base["simulator_learned_distance"],
        **{f"(ii) {name}": r["per_goal"] for name, r in runs.items()}}
for i, per_goal in enumerate(bars.values()):
    got = stats.rate([compare.successes(per_goal)])
    ax.bar(i, got["rate"], 0.6, yerr=[[got["rate"] - got["low"]], [got["high"] - got["rate"]]], capsize=3,
           color="C7" if i == 0 else "C0" if i == 1 else "C1")
labels = list(bars)
ax.set_xticks(range(len(labels)), labels, fontsize=7, rotation=15)
ax.set(ylabel="success rate (95% interval)", ylim=(0, 1), title=f"{task}, seed {seed}: rung (ii) with each variant")
fig.tight_layout()
nb.figs.save(fig, "choices")

# %%
record = nb.close(n_goals=n, planner=asdict(cem_cfg), runs=runs, base_rungs=base,
                  base_distance={"iterations": base_a1["iterations"], "episodes": base_a1["dataset"]["episodes"],
                                 **{k: base_a1["diagnostics"][k] for k in keys}},
                  distance_record=f"a1_distance-{task}-s{seed}", ladder_record=f"a2_mpc-{task}-s{seed}")
env.close()
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import compare
from mbold.distances.choices import CHOICES
from mbold.study.manifest import DIAGNOSTIC, PLANS, Notebook


def said(task: str, r: dict, up: dict) -> list[str]:
    """The sentences that judge a run of this notebook, from its record."""
    base, n = r["base_rungs"], r["n_goals"]
    loss = compare.paired(base["simulator_true_cost"], base["simulator_learned_distance"])
    out = [f"With the true simulator as the model on {n} {task} goals, the base distance reaches "
           f"{compare.rate(base['simulator_learned_distance'])} and the true-state cost "
           f"{compare.rate(base['simulator_true_cost'])}."]
    for name, run in r["runs"].items():
        p = compare.paired(run["per_goal"], base["simulator_learned_distance"])
        share = f", {p['difference'] / loss['difference']:.0%} of that loss" if loss["difference"] > 0 else ""
        out.append(f"{name} ({run['change']}): {compare.rate(run['per_goal'])}; "
                   + compare.difference(name, "base", p) + share + ".")
    return out


STUDY = Notebook(
    reads=(), base_reads=("a1_distance", "a2_mpc"), settings={"choices": "mbold.distances.choices:Choices"},
    evaluation=("eval_pairs",), shared=PLANS, reads_data=False, everywhere=False,
    outcomes={f"MBOLD distance, {name}, true simulator as model": (f"runs.{name}", DIAGNOSTIC) for name in CHOICES},
    curves={f"Q-distance, {name}": f"runs.{name}.learning_curve" for name in CHOICES},
    diagnostics={f"Q-distance, {name}": f"runs.{name}.diagnostics" for name in CHOICES},
    record={"n_goals": int, "planner": dict, "runs": dict, "base_rungs": dict, "base_distance": dict,
            "distance_record": str, "ladder_record": str},
    said=said)
