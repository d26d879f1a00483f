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
# # B.4 Search on the Replay Buffer (SoRB)
#
# SoRB (Eysenbach et al. 2019) plans in a graph instead of a video model: a
# distributional Q-function, trained offline with MBOLD's goals, networks and
# optimiser, predicts how many steps separate two frames (10 bins); a graph over
# dataset frames joins those at most `maxdist` = 4 steps apart, and at each step
# the agent heads for the first waypoint of the shortest path to the goal, or for
# the goal when it is near. As in B.4, goal-conditioned behaviour cloning (the b3
# notebook's policy) drives to the waypoint.

# %% tags=["parameters"]
task = "reach"  # reach, push or door
seed = 0  # training seed, and the seed of the a1, b3 and MBOLD runs it reads
preset = "smoke"  # a setting left None is this preset's (params/<preset>/)
results_dir = ""  # empty: results/<preset>
record_path = ""  # where the runner wants the record; empty when run by hand
study: dict | None = None  # the preset's shared settings (study.yaml): dataset, test goals, goals planned for, device
method: dict | None = None  # B.4's critic and graph over the a1 run's Q-learning (mbold.policies.sorb.SoRBConfig)
evaluation: dict | None = None  # validation pairs, GIFs (mbold.study.manifest.Evaluation)

# %%
import time
from dataclasses import asdict

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from mbold.analysis import compare
from mbold.core import settings
from mbold.learning import train
from mbold.distances import diagnostics, qfunction
from mbold.envs import make
from mbold.data.testgoals import goal
from mbold.evaluate import evaluate, summarise
from mbold.study.session import Session
from mbold.policies import gcbc, sorb

nb = Session("b4_sorb", task, seed, preset, results_dir, record_path, study=study, method=method, evaluation=evaluation)
figs, ds, goals = nb.figs, nb.dataset, nb.goals
a1, b3 = nb.read("a1_distance"), nb.read("b3_gcbc")
base = {k: v for k, v in a1["config"].items() if k not in ("cql", "iterations")}  # A.1's Q-learning, as the a1 run's
cfg = settings.build(sorb.SoRBConfig, {**base, **nb.params["method"]}, task)
iterations, maxdist = cfg.iterations, cfg.maxdist
policy_net, _ = gcbc.fit(ds, gcbc.GCBCConfig(**b3["config"]), seed=seed)  # the b3 policy, cached
shown = ("bins", "iterations", "batch_size", "graph_size", "maxdist", "lr")
pd.Series({**{k: getattr(cfg, k) for k in shown}, "negative_goals": cfg.negatives(task)}, name="value").to_frame()

# %% [markdown]
# ## The distributional distance
# Trained with A.1's goals (future goals and, where the a1 notebook uses them,
# k-NN negatives), networks with 10 outputs and Adam; the cross-entropy to the
# shifted target distribution falls as the critic learns, and the expected
# distance of the data's pairs settles between 1 and 10.

# %%
critic, log = qfunction.fit(task, ds, cfg, seed=seed, kind=sorb.DistributionalQ)
train_seconds = float(log["seconds"].iloc[-1])
print(f"{iterations} updates in {train_seconds:.0f} s ({1000 * train_seconds / iterations:.0f} ms per update)")
fig, axes = plt.subplots(1, 2, figsize=(10, 3))
axes[0].plot(log["update"], log["critic/cross_entropy"]); axes[0].set(title="cross-entropy (both critics)", xlabel="update")
axes[1].plot(log["update"], log["critic/distance1"], label="critic 1")
axes[1].plot(log["update"], log["critic/target_distance"], label="target")
axes[1].set(title="expected distance of the batch (steps)", xlabel="update"); axes[1].legend()
fig.tight_layout()
figs.save(fig, "training")
cost = lambda obs, g: critic.cost(obs, g).cpu().numpy()  # noqa: E731
diag = diagnostics.summary(cost, ds, "val", n=nb.evaluation.eval_pairs, p=cfg.p, seed=seed)
diag

# %% [markdown]
# ## The graph
# `graph_size` training frames, an edge wherever the predicted distance is at most
# `maxdist`. Drawn over the true state the task is about (the hand, or the box
# or door the frame shows), the edges should join nearby states.

# %%
graph, graph_time = sorb.build_graph(critic, ds, cfg, {"config": asdict(cfg), "dataset": ds.meta["key"], "seed": seed})
reach = np.isfinite(graph.lengths) & ~np.eye(len(graph.dist), dtype=bool)
graph_stats = {"nodes": len(graph.dist), "edges": graph.edges, "pairs_scored": graph_time["pairs"],
               "distance_seconds": graph_time["seconds"], "reachable_pairs": float(reach.mean()),
               "median_distance": float(np.median(graph.dist))}
xy = graph.measures["ee_pos"][:, :2] if task == "reach" else (
    graph.measures["obj_pos"][:, 0, :2] if task == "door" else graph.measures["ee_pos"][:, :2])
fig, ax = plt.subplots(figsize=(5, 4.5))
src, dst = np.nonzero((graph.dist <= maxdist) & ~np.eye(len(graph.dist), dtype=bool))
for i, j in list(zip(src, dst))[:3000]:
    ax.plot(*xy[[i, j]].T, color="0.7", lw=0.4, zorder=1)
ax.scatter(*xy.T, s=8, c=graph.dist.mean(1), cmap="viridis", zorder=2)
ax.set(title=f"{task}: {graph.edges} edges over {len(xy)} frames",
       xlabel="handle x (m)" if task == "door" else "hand x (m)", ylabel="y (m)")
figs.save(fig, "graph")
graph_stats

# %% [markdown]
# ## On the test goals
# 30 steps from each goal's start state (on the first `eval_goals`, the planners'
# goals: every step scores the frame against every graph node). The first
# episode's frames are shown beside the waypoint the agent headed for at each step.

# %%
controller = sorb.SoRBPolicy(critic, graph, policy_net)
t0 = time.perf_counter()
rows = evaluate(task, controller, goals, gifs=nb.evaluation.n_gifs, gif_dir=nb.gif_dir(),
                limit=nb.eval_goals, resume=nb.progress("sorb"))
eval_seconds = time.perf_counter() - t0
out = summarise(rows)
g0 = goal(goals, 0)  # the first episode again (the same actions: GCBC and the simulator are deterministic)
env = make(task)
frames = [env.reset(options={"state": g0["start_state"]})[0]]
replay = sorb.SoRBPolicy(critic, graph, policy_net)
replay.reset(env, g0)
for _ in range(30):
    frames.append(env.step(replay.act(frames[-1], {}))[0])
env.close()
shown = list(range(0, 30, 5))
fig, axes = plt.subplots(2, len(shown) + 1, figsize=(1.6 * (len(shown) + 1), 3.6))
for col, t in enumerate(shown):
    node = replay.log[t]["node"]
    axes[0, col].imshow(frames[t]); axes[0, col].set_title(f"t={t}", fontsize=8)
    axes[1, col].imshow(g0["goal_image"] if node is None else graph.images[node])
    axes[1, col].set_title("goal" if node is None else f"waypoint {node}", fontsize=7)
axes[0, -1].imshow(frames[-1]); axes[0, -1].set_title("t=30", fontsize=8)
axes[1, -1].imshow(g0["goal_image"]); axes[1, -1].set_title("goal", fontsize=8)
for ax in axes.ravel():
    ax.axis("off")
figs.save(fig, "waypoints")
via_graph = float(np.mean([s["node"] is not None for s in replay.log]))
table = pd.DataFrame({"sorb": out}).T
mbold = compare.mbold_run(nb.read("a2_mpc"))["per_goal"]
table.loc["sorb (MBOLD's goals)"] = pd.Series(summarise(rows[:len(mbold)]))
table.loc["gcbc (b3)"] = pd.Series(summarise(b3["per_goal"]))
table.loc["mbold (a2)"] = pd.Series(summarise(mbold))
table

# %% [markdown]
# ## Beside the paper
# B.4 reports only that GCBC reaches waypoints far better than the Q-learned
# policy; the paper's comparison (its main text) has MBOLD ahead of SoRB. The
# sentences below set this run beside MBOLD's and GCBC's on the same goals.

# %%
record = nb.close(**out, per_goal=rows, config=asdict(cfg), train_seconds=train_seconds, eval_seconds=eval_seconds,
                  diagnostics=diag, graph=graph_stats, via_graph=via_graph,
                  learning_curve=train.curve(log, "critic/cross_entropy"))
print(nb.said(record))

# %% tags=["study"]
# What the study knows of this notebook (mbold.study.manifest.Notebook): what it reads, its
# settings, what its record holds and where its outcomes lie. The runner reads this cell
# without running the notebook, and no run's fingerprint holds it.
from mbold.analysis import compare, findings
from mbold.study.manifest import A2, MAIN, PLANS, Notebook
from mbold.study.schema import DISTANCE, NUMBER, ON_GOALS


def said(task: str, r: dict, up: dict) -> list[str]:
    """The sentences that judge a run of this notebook, from its record and those it read."""
    return [f"SoRB reaches {r['success_rate']:.0%} of all {r['n_goals']} {task} goals (GCBC alone "
            f"{up['b3_gcbc']['success_rate']:.0%}); in the first episode it headed for a graph waypoint on "
            f"{r['via_graph']:.0%} of the steps. "
            + compare.beside_mbold("SoRB", task, r["per_goal"], findings.mbold_rows(up), r["diagnostics"],
                                   up["a1_distance"]["diagnostics"])]


STUDY = Notebook(
    reads=(*A2, "b3_gcbc"), settings={"method": "mbold.policies.sorb:SoRBConfig"},
    evaluation=("eval_pairs", "n_gifs"), shared=PLANS, outcomes={"SoRB": ("", MAIN)},
    curves={"SoRB distributional Q": "learning_curve"}, diagnostics={"SoRB distributional Q": "diagnostics"},
    record={**ON_GOALS, **DISTANCE, "eval_seconds": NUMBER, "graph": dict, "via_graph": NUMBER},
    said=said)
