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
seed = 0  # training seed, and the seed of the MBOLD runs compared with
preset = "smoke"
results_dir = "results/smoke"
record_path = ""  # where the runner wants the record; empty when run by hand
episodes = 20  # dataset episodes, as in the a3 notebook (paper: 10,000)
dataset_seed = 0  # the dataset's seed
n_goals = 5  # test goals, as in the a3 notebook (paper: 100)
goal_seed = 2021  # seed of the test goals
shooting_actions = 100  # C.3: uniform actions in the target's and the policy's maximum
iterations: int | None = None  # updates; None: as many as MBOLD's distance (the a1 record)
eval_pairs = 200  # validation pairs for the Spearman and AUC diagnostics
n_gifs = 2  # episode GIFs
device = "auto"  # auto: CUDA when available

# %%
from dataclasses import asdict

import matplotlib.pyplot as plt
import pandas as pd

from mbold import results, tables, train
from mbold.data import CollectConfig, collect
from mbold.distances import diagnostics, qfunction
from mbold.envs.testgoals import GoalConfig, load_or_make
from mbold.evaluate import evaluate, summarise
from mbold.policies import qpolicy

figs = results.Figures(results_dir, f"c3_q_policy-{task}-s{seed}")
ds = collect(CollectConfig(task=task, episodes=episodes, seed=dataset_seed))
goals = load_or_make(GoalConfig(task=task, n_goals=n_goals, seed=goal_seed))
a1 = results.read_record(results_dir, "a1_distance", task, seed)
base = dict(a1["config"], **({"iterations": iterations} if iterations else {}))
cfg = qpolicy.QShootingConfig(**base, shooting_actions=shooting_actions)
q, log = qfunction.fit(task, ds, cfg, seed=seed, device=device, kind=qpolicy.QShooting)
mbold_q, _ = qfunction.fit(task, ds, qfunction.QConfig(**a1["config"]), seed=seed, device=device)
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
diag = diagnostics.summary(lambda o, g: q.cost(o, g).cpu().numpy(), ds, "val", n=eval_pairs, p=cfg.p, seed=seed)
pd.DataFrame({"random-shooting Q": diag, "mbold Q-distance (a1)": {k: a1["diagnostics"][k] for k in diag}}).T

# %% [markdown]
# ## The policies on the test goals
# The random-shooting Q-policy (C.3), and the actor of MBOLD's own Q-learning,
# both acting directly for 30 steps, beside MBOLD's planner on the goals it
# planned for (the a2 record).

# %%
runs = {}
for name, ctrl in (("q_policy", qpolicy.QPolicy(q.eval(), seed=seed)), ("mbold_actor", qpolicy.ActorPolicy(mbold_q))):
    rows = evaluate(task, ctrl, goals, progress=True, gifs=n_gifs, gif_dir=f"{results_dir}/gifs/c3_q_policy-{task}-s{seed}-{name}")
    runs[name] = {**summarise(rows), "per_goal": rows}
a2 = results.read_record(results_dir, "a2_mpc", task, seed)
main = tables.mbold_run(a2)
n = main["n_goals"]
table = pd.DataFrame({k: summarise(v["per_goal"][:n]) for k, v in runs.items()}).T
table.loc["mbold planner (a2)"] = pd.Series(summarise(main["per_goal"]))
table.loc["q_policy (all goals)"] = pd.Series(summarise(runs["q_policy"]["per_goal"]))
planner, qp, actor = (table.loc[k, "success_rate"] for k in ("mbold planner (a2)", "q_policy", "mbold_actor"))
order = "holds" if planner > qp > actor else "does not hold"
verdict = (f"On the same {n} {task} goals: MBOLD's planner {planner:.0%}, the random-shooting Q-policy {qp:.0%}, "
           f"MBOLD's actor {actor:.0%}. The paper's order (planner far ahead, then the Q-policy, the actor last) "
           f"{order} here.")
print(verdict)
table

# %% [markdown]
# ## Beside the paper
# C.3: the actor of MBOLD's Q-learning "performs extremely poorly"; the
# random-shooting Q-policy does much better but far worse than planning with the
# video model. The table and the sentence above set ours beside that order, on the
# same goals.

# %%
if record_path:
    results.write_record(record_path, **runs["q_policy"], runs=runs, config=asdict(cfg), train_seconds=train_seconds,
                         diagnostics=diag, distance_record=f"a1_distance-{task}-s{seed}", figures=figs.saved,
                         learning_curve=train.curve(log, "critic/bellman"), summary=verdict)
