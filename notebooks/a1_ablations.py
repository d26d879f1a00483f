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
seed = 0  # training seed, and the seed of the a1 and a2 runs it changes
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, goals planned for, device
ablations: dict | None = None  # which of A.1's ablations (mbold.distances.qfunction.Ablations)
evaluation: dict | None = None  # validation pairs, GIFs per variant (mbold.study.manifest.Evaluation)

# %%
import pandas as pd

from mbold.analysis import compare
from mbold.learning import train
from mbold.distances import diagnostics, qfunction
from mbold.evaluate import summarise
from mbold.study.session import Session

nb = Session("a1_ablations", task, seed, preset, results_dir, record_path, study=study, ablations=ablations,
             evaluation=evaluation)
ds, variants, eval_pairs = nb.dataset, nb.config("ablations").variants, nb.evaluation.eval_pairs
a1, (a2, _, _) = nb.read("a1_distance"), nb.mbold  # MBOLD's distance, video model and planner

# %% [markdown]
# ## Train, check and plan with each variant

# %%
runs = {}
for name in variants:
    cfg = qfunction.QConfig(**{**a1["config"], **qfunction.ABLATIONS[name]})
    q, log = qfunction.fit(task, ds, cfg, seed=seed)
    diag = diagnostics.summary(lambda o, g: q.cost(o, g).cpu().numpy(), ds, "val", n=eval_pairs, p=cfg.p, seed=seed)
    out = nb.plan(q.cost, f"mbold_{name}", gif_suffix=f"-{name}")
    runs[name] = {**out, "change": qfunction.ABLATIONS[name], "diagnostics": diag,
                  "train_seconds": float(log["seconds"].iloc[-1]), "learning_curve": train.curve(log, "critic/bellman")}

# %%
n = runs[variants[0]]["n_goals"]  # every variant plans on the same goals
keys = ("spearman", "auc_future_vs_negative")
mbold = compare.mbold_run(a2)["per_goal"][:n]
rows = {"mbold (a1, a2)": {**summarise(mbold), **{k: a1["diagnostics"][k] for k in keys}}}
rows.update({name: {**summarise(r["per_goal"]), **{k: r["diagnostics"][k] for k in keys}} for name, r in runs.items()})
table = pd.DataFrame(rows).T
table

# %% [markdown]
# ## Beside the paper
# Door sliding: 41% without CQL against 58% with it; the two reward schemes within
# one standard deviation. The sentences below judge both on this run's goals by
# `mbold.analysis.stats`' rule (a paired difference's 95% interval); the tables notebook
# judges them on every seed's goals.

# %%
record = nb.close(runs=runs, n_goals=n, video_record=f"a2_mpc-{task}-s{seed}",
                  distance_record=f"a1_distance-{task}-s{seed}")
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import compare, findings
from mbold.study.manifest import A2, ABLATION, PLANS, Notebook


def said(task: str, r: dict, up: dict) -> list[str]:
    """The sentences that judge a run of this notebook, from its record and those it read."""
    runs, n = r["runs"], r["n_goals"]
    mbold = findings.mbold_rows(up)[:n]
    out = []
    if "no_cql" in runs:  # the paper, door sliding: 41% without CQL, 58% with
        p = compare.paired(mbold, runs["no_cql"]["per_goal"],
                           paper_effect=compare.CQL_EFFECT_DOOR if task == "door" else None)
        out.append(f"On {n} {task} goals without CQL {compare.rate(runs['no_cql']['per_goal'])}, with it "
                   f"{compare.rate(mbold)} (paper, door sliding: 41% and 58%). "
                   + compare.judged("CQL raises success", "with", "without", p))
    if "rewards_0_1" in runs:
        p = compare.paired(runs["rewards_0_1"]["per_goal"], mbold, same=True)
        out.append(f"Rewards (0, 1) {compare.rate(runs['rewards_0_1']['per_goal'])} against (1, 10) "
                   f"{compare.rate(mbold)}. " + compare.judged("the two reward schemes do the same", "(0, 1)",
                                                                "(1, 10)", p))
    return out


STUDY = Notebook(
    reads=A2, settings={"ablations": "mbold.distances.qfunction:Ablations"}, evaluation=("eval_pairs", "n_gifs"),
    shared=PLANS, outcomes={"MBOLD without CQL": ("runs.no_cql", ABLATION),
                            "MBOLD, rewards (0, 1)": ("runs.rewards_0_1", ABLATION)},
    curves={"Q-distance, no_cql": "runs.no_cql.learning_curve",
            "Q-distance, rewards_0_1": "runs.rewards_0_1.learning_curve"},
    diagnostics={"Q-distance, no_cql": "runs.no_cql.diagnostics",
                 "Q-distance, rewards_0_1": "runs.rewards_0_1.diagnostics"},
    record={"runs": dict, "n_goals": int, "video_record": str, "distance_record": str},
    said=said)
