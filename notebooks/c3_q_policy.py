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
# # C.3 Acting with the Q-function instead of planning
#
# MBOLD's Q-learning trains an actor to maximise its critics; a policy comes for
# free. C.3 reports that this actor acts very poorly and that a variant does
# better: Q-learning whose target maximises over 100 uniform random actions in
# place of the actor, acting at test time with the best of 100 random actions.
# This notebook trains that variant with everything else as MBOLD's distance (the
# a1 record's configuration) and evaluates both policies on the test goals, beside
# MBOLD's planner.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed, and the seed of the MBOLD run compared with
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, device
method: dict | None = None  # C.3's Q-learning over the a1 run's (mbold.policies.qpolicy.QShootingConfig)
evaluation: dict | None = None  # validation pairs, GIFs (mbold.study.manifest.Evaluation)

# %%
from dataclasses import asdict

import matplotlib.pyplot as plt
import pandas as pd

from mbold.analysis import compare
from mbold.core import settings
from mbold.learning import train
from mbold.distances import qfunction
from mbold.evaluate import evaluate, summarise
from mbold.study.session import Session
from mbold.policies import qpolicy

nb = Session("c3_q_policy", task, seed, preset, results_dir, record_path, study=study, method=method,
             evaluation=evaluation)
figs, ds, goals = nb.figs, nb.dataset, nb.goals
a1 = nb.read("a1_distance")
cfg = settings.build(qpolicy.QShootingConfig, {**a1["config"], **nb.params["method"]}, task)  # the a1 run's, changed
q, log = qfunction.fit(task, ds, cfg, seed=seed, kind=qpolicy.QShooting)
mbold_q, _ = qfunction.fit(task, ds, qfunction.QConfig(**a1["config"]), seed=seed)
train_seconds = float(log["seconds"].iloc[-1])
print(f"{cfg.iterations} updates in {train_seconds:.0f} s on {q.device}")

# %% [markdown]
# ## Training
# The Bellman error and the Q of dataset actions against random ones (CQL keeps
# the latter lower).

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 3))
axes[0].plot(log["update"], log["critic/bellman"]); axes[0].set(title="Bellman error", yscale="log")
axes[1].plot(log["update"], log["critic/q1"], label="dataset actions")
if "cql/q_random" in log:
    axes[1].plot(log["update"], log["cql/q_random"], label="random actions")
axes[1].set(title="Q"); axes[1].legend()
for ax in axes:
    ax.set_xlabel("update")
fig.tight_layout()
figs.save(fig, "training")
diag, table = nb.diagnostics(lambda o, g: q.cost(o, g).cpu().numpy(), "random-shooting Q")
table

# %% [markdown]
# ## The policies on the test goals
# The random-shooting Q-policy (C.3), and the actor of MBOLD's own Q-learning,
# both acting directly for 30 steps, beside MBOLD's planner on the goals it
# planned for (the a2 record).

# %%
runs = {}
for name, ctrl in (("q_policy", qpolicy.QPolicy(q.eval(), seed=seed)), ("mbold_actor", qpolicy.ActorPolicy(mbold_q))):
    rows = evaluate(task, ctrl, goals, gifs=nb.evaluation.n_gifs, gif_dir=nb.gif_dir(f"-{name}"),
                    resume=nb.progress(name))
    runs[name] = {**summarise(rows), "per_goal": rows}
main = compare.mbold_run(nb.read("a2_mpc"))
n = main["n_goals"]
table = pd.DataFrame({k: summarise(v["per_goal"][:n]) for k, v in runs.items()}).T
table.loc["mbold planner (a2)"] = pd.Series(summarise(main["per_goal"]))
table.loc["q_policy (all goals)"] = pd.Series(summarise(runs["q_policy"]["per_goal"]))
table

# %% [markdown]
# ## Beside the paper
# C.3: the actor of MBOLD's Q-learning "performs extremely poorly"; the
# random-shooting Q-policy does much better but far worse than planning with the
# video model. The table above and the sentences below set ours beside that order,
# on the same goals.

# %%
record = nb.close(**runs["q_policy"], runs=runs, config=asdict(cfg), train_seconds=train_seconds, diagnostics=diag,
                  distance_record=f"a1_distance-{task}-s{seed}", learning_curve=train.curve(log, "critic/bellman"))
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import compare, findings
from mbold.study.manifest import A2, ABLATION, Notebook
from mbold.study.schema import DISTANCE, ON_GOALS


def said(task: str, r: dict, up: dict) -> list[str]:
    """The sentences that judge a run of this notebook, from its record and those it read."""
    planner = findings.mbold_rows(up)
    n = len(planner)
    qp, actor = r["runs"]["q_policy"]["per_goal"][:n], r["runs"]["mbold_actor"]["per_goal"][:n]
    return [f"On the same {n} {task} goals: MBOLD's planner {compare.rate(planner)}, the random-shooting Q-policy "
            f"{compare.rate(qp)}, MBOLD's actor {compare.rate(actor)}. The paper's order, planner first, then the "
            "Q-policy, the actor last: "
            + compare.judged("the planner beats the Q-policy", "planner", "Q-policy", compare.paired(planner, qp))
            + " " + compare.judged("the Q-policy beats the actor", "Q-policy", "actor", compare.paired(qp, actor))]


STUDY = Notebook(
    reads=A2, settings={"method": "mbold.policies.qpolicy:QShootingConfig"}, evaluation=("eval_pairs", "n_gifs"),
    outcomes={"Q-function policy": ("runs.q_policy", ABLATION),
              "MBOLD's actor as policy": ("runs.mbold_actor", ABLATION)},
    curves={"random-shooting Q": "learning_curve"}, diagnostics={"random-shooting Q": "diagnostics"},
    record={**ON_GOALS, **DISTANCE, "runs": dict, "distance_record": str},
    said=said)
