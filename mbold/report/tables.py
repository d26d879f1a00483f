"""The study's tables, built from the records of one preset.

Every record says how a method did on one task and seed. ``outcomes`` turns the
records into one row per (method, task, seed) with the success rate and the
number of goals; ``on_common_goals`` scores every row of a task on the goals all
its methods were evaluated on (the cpu preset plans on the first 20 of the 100
test goals, the policies act on all of them); ``success_table`` gives per method
and task the success rate with its 95% interval (``mbold.analysis.stats.rate``), the
standard deviation over seeds, and the number of seeds and goals. A method without
a record for a task is missing there (NaN), never 0.
"""
from __future__ import annotations

import re
from collections import Counter

import numpy as np
import pandas as pd

from mbold.analysis import compare, stats
from mbold.analysis.compare import mbold_run
from mbold.core.tasks import SPECS, TASKS
from mbold.study import budget, presets
from mbold.study import records as records_
from mbold.study.machine import path_of
from mbold.study.manifest import ABLATION, CURVE_MODELS, DIAGNOSTIC, MAIN, NOTEBOOK, REFERENCE, at  # noqa: F401


def _summary(d: dict) -> dict:
    per_goal = d.get("per_goal")
    return {"success_rate": d["success_rate"], "n_goals": d["n_goals"],
            "per_goal": {g["goal"]: bool(g["success"]) for g in per_goal} if per_goal else None}


def record_outcomes(rec: dict) -> list[dict]:
    """(method, group, success_rate, n_goals, per_goal) of every controller a record
    evaluated, where its notebook's declaration says it lies (``NOTEBOOK[...].outcomes``)."""
    declared = NOTEBOOK.get(rec.get("notebook"))
    offered = declared.outcomes if declared else {}
    found = ((method, group, at(rec, path)) for method, (path, group) in offered.items())
    return [{"method": method, "group": group, **_summary(d)} for method, group, d in found if d is not None]


def outcomes(records: list[dict]) -> pd.DataFrame:
    """One row per (method, task, seed) of every record."""
    rows = [{**o, "task": r["task"], "seed": r["seed"], "notebook": r["notebook"]}
            for r in records for o in record_outcomes(r)]
    cols = ["method", "group", "task", "seed", "success_rate", "n_goals", "notebook", "per_goal"]
    return pd.DataFrame(rows, columns=cols)


def on_common_goals(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with each task's rows scored on the first n test goals, n the fewest
    any main method or reference of the task was evaluated on (the ablations and
    diagnostics, which may run on fewer goals, do not count), from the rows'
    per-goal outcomes, so that every method of a task is compared on the same goals.
    A row evaluated on more goals without per-goal outcomes cannot be re-scored: an
    error names it."""
    out = df.copy()
    fewest = df[df["group"].isin([MAIN, REFERENCE])].groupby("task")["n_goals"].min()
    for task, n in fewest.items():
        for i, row in df[(df["task"] == task) & (df["n_goals"] > n)].iterrows():
            if not row["per_goal"] or any(g not in row["per_goal"] for g in range(n)):
                raise ValueError(f"{row['method']} on {task} (seed {row['seed']}, {row['notebook']}): "
                                 f"{row['n_goals']} goals without the per-goal outcomes of the first {n}")
            out.at[i, "success_rate"] = float(np.mean([row["per_goal"][g] for g in range(n)]))
            out.at[i, "n_goals"] = n
    return out


STATS = ("mean", "low", "high", "std", "seeds", "goals")


def _interval(rows: pd.DataFrame) -> tuple[float, float]:
    """The 95% interval of the success over ``rows`` (one per seed), goals as clusters
    (``stats.rate``): each seed's outcomes on its first ``n_goals`` goals, in goal
    order, from the rows' per-goal outcomes. Rows without them (hand-made or older
    records) stand for their counts with the successes on the first goals of every
    seed: for one seed that is Wilson's interval of the count, for several the widest
    interval the counts allow (the seeds' successes on the same goals)."""
    if all(isinstance(pg, dict) and len(pg) >= n for pg, n in zip(rows["per_goal"], rows["n_goals"])):
        outcomes = [[pg[g] for g in sorted(pg)[:int(n)]] for pg, n in zip(rows["per_goal"], rows["n_goals"])]
    else:
        counts = [(int(round(r * n)), int(n)) for r, n in zip(rows["success_rate"], rows["n_goals"])]
        outcomes = [[1] * k + [0] * (n - k) for k, n in counts]
    r = stats.rate(outcomes)
    return r["low"], r["high"]


def success_table(df: pd.DataFrame, tasks=TASKS) -> pd.DataFrame:
    """Per method (rows) and task: the mean over seeds of the success rate, its 95%
    interval over every seed's goals (``low``, ``high``), the std over seeds (NaN for
    one seed), the number of seeds and of goals per seed (columns ``(task, stat)``); no rows
    where ``df`` has none (a preset that runs none of the methods)."""
    if not len(df):
        return pd.DataFrame(columns=pd.MultiIndex.from_tuples([(t, s) for t in tasks for s in STATS]))
    g = df.groupby(["method", "task"])
    if "per_goal" not in df:
        df = df.assign(per_goal=None)
        g = df.groupby(["method", "task"])
    intervals = g[["success_rate", "n_goals", "per_goal"]].apply(_interval)
    table = pd.DataFrame({"mean": g["success_rate"].mean(), "low": intervals.str[0], "high": intervals.str[1],
                          "std": g["success_rate"].std(ddof=1), "seeds": g["seed"].nunique(), "goals": g["n_goals"].min()})
    wide = table.unstack("task")
    wide.columns = wide.columns.swaplevel(0, 1)
    order = [(t, s) for t in tasks for s in STATS]
    wide = wide.reindex(columns=pd.MultiIndex.from_tuples(order))
    groups = df.drop_duplicates("method").set_index("method")["group"]
    rank = {MAIN: 0, REFERENCE: 1, ABLATION: 2, DIAGNOSTIC: 3}
    return wide.loc[sorted(wide.index, key=lambda m: (rank.get(groups[m], 9), m))]


def cell(mean: float, low: float, high: float, std: float, seeds, goals) -> str:
    """'0.57 ± 0.05 [0.50, 0.64] (3 x 100)': the mean, the std over seeds, the 95%
    interval, seeds x goals per seed; '0.90 [0.70, 0.97] (1 x 20)' for one seed; '—'
    when missing."""
    if mean is None or np.isnan(mean):
        return "—"
    spread = "" if std is None or np.isnan(std) else f" ± {std:.2f}"
    return f"{mean:.2f}{spread} [{low:.2f}, {high:.2f}] ({int(seeds)} x {int(goals)})"


def front_markdown(records: list[dict], tasks=TASKS) -> str:
    """The README's result table: the main methods and references on each task's
    common goals (``markdown`` of their ``success_table``)."""
    df = on_common_goals(outcomes(records))
    return markdown(success_table(df[df["group"].isin([MAIN, REFERENCE])], tasks))


def markdown(table: pd.DataFrame, label: str = "method") -> str:
    """A success table as Markdown: one column per task, cells from ``cell``."""
    tasks = list(dict.fromkeys(t for t, _ in table.columns))
    lines = [f"| {label} | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for method, row in table.iterrows():
        cells = [cell(*(row[(t, s)] for s in STATS)) for t in tasks]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def diagnostics_table(records: list[dict]) -> pd.DataFrame:
    """Per (cost, task, seed): the distance diagnostics (Spearman against steps, AUC
    of future against negative goals) of every learned cost, and per (task, seed)
    the video model's mean PSNR against the copy baseline and the planner's time."""
    rows = []
    for r in records:
        declared, base = NOTEBOOK.get(r.get("notebook")), {"task": r.get("task"), "seed": r.get("seed")}
        if declared is None:
            continue
        for name, path in declared.diagnostics.items():
            d = at(r, path)
            if d:
                rows.append({**base, "cost": name, "spearman": d["spearman"], "auc": d["auc_future_vs_negative"],
                             "spearman_hand_distance": d.get("spearman_hand_distance")})
        v = at(r, declared.video) if declared.video else None
        if v:
            rows.append({**base, "cost": "video model", "psnr": float(np.mean(v["psnr"])),
                         "psnr_copy": float(np.mean(v["psnr_copy"])), "psnr_step13": v["psnr"][-1],
                         "psnr_copy_step13": v["psnr_copy"][-1], "seconds_per_plan": r["seconds_per_plan"]})
    return pd.DataFrame(rows)


LADDER = ("(i) true simulator, true-state cost", "(ii) true simulator, learned distance",
          "(iii) video model, learned distance (MBOLD)", "(iv) video model, pixel cost (Visual Foresight)",
          "(v) true simulator, pixel cost")


def ladder_table(records: list[dict]) -> pd.DataFrame:
    """The planning ladder per task on the a2 records' ladder goals, as a
    ``success_table`` of its rungs (rows of ``LADDER``; (iv) from the b5 record's runs
    on the same goals). A rung without a record (or, for (v), a record from before
    it) is NaN, and a rung no task has is left out."""
    df = ladder_rows(records)
    if not len(df):
        return pd.DataFrame()
    t = success_table(df, [c for c in TASKS if c in set(df["task"])])
    return t.reindex([x for x in LADDER if x in t.index])


def ladder_rows(records: list[dict]) -> pd.DataFrame:
    """The ladder's rungs as ``outcomes`` rows (method: the rung), on each a2 record's ladder goals."""
    b5 = {(r["task"], r["seed"]): r for r in records if r.get("notebook") == "b5_visual_foresight"}
    rows = []
    for r in records:
        if r.get("notebook") != "a2_mpc" or not r.get("ladder"):
            continue
        lad, n = r["ladder"], r["ladder"]["goals"]
        vf = b5.get((r["task"], r["seed"]))
        rungs = [lad["simulator_true_cost"], lad["simulator_learned_distance"], mbold_run(r),
                 vf if vf and len(vf.get("per_goal") or ()) >= n else None, lad.get("simulator_pixel_cost")]
        for name, d in zip(LADDER, rungs):
            if d is None:
                continue
            per_goal = {g["goal"]: bool(g["success"]) for g in d["per_goal"][:n]} if d.get("per_goal") else None
            rate = float(np.mean(list(per_goal.values()))) if per_goal else d["success_rate"]
            rows.append({"method": name, "group": DIAGNOSTIC, "task": r["task"], "seed": r["seed"], "n_goals": n,
                         "success_rate": rate, "per_goal": per_goal})
    return pd.DataFrame(rows)


SCALE_RUNGS = {"simulator_true_cost": "(i) true simulator, true-state cost",
               "simulator_learned_distance": "(ii) true simulator, learned distance",
               "video_learned_distance": "(iii) video model, learned distance (MBOLD)"}


def _scale_outcomes(recs: list[dict], rung: str, which: str) -> list[list[int]]:
    """Per seed (the records'), the successes of rung ``rung`` with the base preset's distance
    (``which`` "base_rungs") or the run's own ("rungs"), on the goals both planned for that seed."""
    out = []
    for r in recs:
        n = min(len(r["base_rungs"][k]["per_goal"]) for k in r["base_rungs"])
        n = min([n, *(len(v["per_goal"]) for v in r["rungs"].values())])
        out.append(compare.successes(r[which][rung]["per_goal"][:n]) if rung in r[which] else [])
    return out


def _two_paths(recs: list[dict], rung: str) -> int:
    """How many of the goals rung ``rung`` planned with both distances (over the records'
    seeds) were played on two compute paths, the base preset's row on one and the run's on
    another (``machine.path_of`` of each row's machine): their difference holds the paths'."""
    return sum(path_of(a.get("machine", "")) != path_of(b.get("machine", ""))
               for r in recs if rung in r["rungs"] and rung in r["base_rungs"]
               for a, b in zip(r["rungs"][rung]["per_goal"], r["base_rungs"][rung]["per_goal"]))


def scale_table(records: list[dict]) -> pd.DataFrame:
    """Per task and rung of the a2 ladder, over the seeds of the a1_scale records (a preset
    that trains the distance at another scale than its base): the success rate with the base
    preset's distance and with this preset's (each with its 95% interval, ``stats.rate``), and
    this minus base paired on the same goals and seeds (``stats.paired``: goals as clusters);
    for rung (ii), the share of the base distance's loss to rung (i) that this preset's
    recovers ((ii) this - (ii) base) / ((i) - (ii) base), ``stats.share``; and how many of
    the paired goals the two distances played on different compute paths. Each a1_scale
    record plans on the goals its seed's rungs all have."""
    rows = []
    for task in TASKS:
        recs = sorted((r for r in records if r.get("notebook") == "a1_scale" and r.get("task") == task),
                      key=lambda r: r["seed"])
        if not recs:
            continue
        d = recs[0]["distances"]
        for rung, label in SCALE_RUNGS.items():
            base, ours = _scale_outcomes(recs, rung, "base_rungs"), _scale_outcomes(recs, rung, "rungs")
            row = {"task": task, "rung": label, "seeds": len(recs), "goals": min(len(b) for b in base),
                   "scales": f"{d['base']['iterations']:,} updates on {d['base']['episodes']:,} episodes, "
                             f"{d['ours']['iterations']:,} on {d['ours']['episodes']:,}"}
            for name, o in (("base", base), ("this", ours)):
                if any(o):
                    rate = stats.rate(o)
                    row.update({f"{name} rate": rate["rate"], f"{name} low": rate["low"], f"{name} high": rate["high"]})
            if any(ours):
                diff = stats.paired(ours, base)
                row.update({"this - base": diff["difference"], "low": diff["low"], "high": diff["high"],
                            "p": diff["p"], "goals on two paths": _two_paths(recs, rung)})
            if rung == "simulator_learned_distance":
                ceiling = _scale_outcomes(recs, "simulator_true_cost", "base_rungs")
                gain = [np.subtract(a, b) for a, b in zip(ours, base)]
                loss = [np.subtract(c, b) for c, b in zip(ceiling, base)]
                got = stats.share(gain, loss)
                row.update({"share recovered": got["share"], "share low": got["low"], "share high": got["high"]})
            rows.append(row)
    return pd.DataFrame(rows)


def scale_along_training(records: list[dict]) -> pd.DataFrame:
    """Rung (ii) with each distance an a1 run kept along its training (the a1_scale records'
    ``along_training``), then with the finished one, beside the base preset's distance on the
    same seed: per task, seed and update, the success rate and its Wilson interval on the goals
    planned, and the a1 log's validation Spearman there."""
    rows = []
    for r in (r for r in records if r.get("notebook") == "a1_scale" and r.get("along_training")):
        d = r["distances"]
        points = [(int(k), v["per_goal"], v.get("spearman")) for k, v in r["along_training"].items()]
        points += [(d["ours"]["iterations"], r["rungs"]["simulator_learned_distance"]["per_goal"],
                    d["ours"]["spearman"])]
        base = r["base_rungs"]["simulator_learned_distance"]["per_goal"]
        for update, rows_, spearman in sorted(points):
            rate = stats.rate([compare.successes(rows_)])
            rows.append({"task": r["task"], "seed": r["seed"], "update": update, "episodes": d["ours"]["episodes"],
                         "rate": rate["rate"], "low": rate["low"], "high": rate["high"], "goals": len(rows_),
                         "spearman": spearman})
        rate = stats.rate([compare.successes(base)])
        rows.append({"task": r["task"], "seed": r["seed"], "update": d["base"]["iterations"],
                     "episodes": d["base"]["episodes"], "rate": rate["rate"], "low": rate["low"],
                     "high": rate["high"], "goals": len(base), "spearman": d["base"]["spearman"]})
    return pd.DataFrame(rows)


def scale_figure(table: pd.DataFrame, along: pd.DataFrame):
    """``scale_table`` as bars (per task, each rung with the base preset's distance and with
    this preset's, 95% intervals), beside ``scale_along_training``'s rung (ii) against the
    update (this preset's data: a line; the base preset's: a square). Returns the figure."""
    import matplotlib.pyplot as plt

    tasks = list(dict.fromkeys(table["task"]))
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
    for i, name in enumerate(("base", "this")):
        for j, task in enumerate(tasks):
            t = table[table["task"] == task].reset_index(drop=True)
            if f"{name} rate" not in t:
                continue
            t = t[t[f"{name} rate"].notna()]  # rung (i) is the base's alone
            x = j * 4 + t.index.to_numpy() + (i - 0.5) * 0.4
            mean = t[f"{name} rate"].to_numpy(dtype=float)
            err = np.nan_to_num(np.vstack([mean - t[f"{name} low"], t[f"{name} high"] - mean]).astype(float))
            axes[0].bar(x, np.nan_to_num(mean), 0.4, yerr=err, capsize=2, color=f"C{i}",
                        label=("the base preset's distance" if name == "base" else "this preset's") if j == 0 else None)
    axes[0].set_xticks([j * 4 + k for j in range(len(tasks)) for k in range(3)],
                       [f"{task} ({r})" for task in tasks for r in ("i", "ii", "iii")], fontsize=7)
    axes[0].set(ylabel="success rate (95% interval)", ylim=(0, 1), title="the ladder's rungs at two scales")
    axes[0].legend(fontsize=7)
    for (task, seed), g in along.groupby(["task", "seed"]) if len(along) else ():
        mine = g[g["episodes"] == g["episodes"].max()]
        line = axes[1].errorbar(mine["update"], mine["rate"], yerr=[mine["rate"] - mine["low"],
                                                                    mine["high"] - mine["rate"]],
                                marker="o", capsize=2, label=f"{task}, seed {seed}")
        other = g[g["episodes"] != g["episodes"].max()]
        axes[1].plot(other["update"], other["rate"], "s", color=line[0].get_color())
    axes[1].set(xscale="log", xlabel="updates (squares: the base preset's distance)", ylim=(0, 1),
                ylabel="rung (ii) success rate", title="rung (ii) along the training")
    if len(along):
        axes[1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def interval_bars(table: pd.DataFrame, ax, title: str = "") -> None:
    """A ``success_table`` as grouped bars on ``ax``: one group per task, one bar per
    row, each with its 95% interval."""
    tasks = list(dict.fromkeys(t for t, _ in table.columns))
    width = 0.8 / max(len(table), 1)
    for i, (name, row) in enumerate(table.iterrows()):
        mean = np.array([row[(t, "mean")] for t in tasks], dtype=float)
        low, high = (np.array([row[(t, s)] for t in tasks], dtype=float) for s in ("low", "high"))
        err = np.nan_to_num(np.vstack([mean - low, high - mean]))
        ax.bar(np.arange(len(tasks)) + i * width, np.nan_to_num(mean), width, yerr=err, capsize=2, label=name)
    ax.set_xticks(np.arange(len(tasks)) + 0.4 - width / 2, tasks)
    ax.set(ylabel="success rate (95% interval)", ylim=(0, 1), title=title)
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.1))  # below: the bars reach 1


def frame_markdown(frame: pd.DataFrame, index: bool = True, digits: int = 3) -> str:
    """Any small DataFrame as a Markdown table (floats rounded to ``digits``)."""
    def fmt(v):
        if isinstance(v, float):
            return "—" if np.isnan(v) else f"{v:.{digits}f}"
        return str(v)

    names = [str(n) for n in (frame.index.names if index else [])]
    head = [n if n != "None" else "" for n in names] + [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, row in frame.iterrows():
        keys = (list(key) if isinstance(key, tuple) else [key]) if index else []
        lines.append("| " + " | ".join([fmt(k) for k in keys] + [fmt(v) for v in row]) + " |")
    return "\n".join(lines) + "\n"


def learning_curves(records: list[dict]) -> pd.DataFrame:
    """One row per point of every learning curve the records keep (``train.curve``),
    where their notebooks' declarations say (``NOTEBOOK[...].curves``): model, task,
    seed, metric, update, value."""
    rows = []
    for r in records:
        declared = NOTEBOOK.get(r.get("notebook"))
        for model, path in (declared.curves if declared else {}).items():
            c = at(r, path)
            if c:
                rows += [{"model": model, "task": r["task"], "seed": r["seed"], "metric": c["metric"],
                          "update": u, "value": v} for u, v in zip(c["update"], c["value"])]
    return pd.DataFrame(rows, columns=["model", "task", "seed", "metric", "update", "value"])


def wall_times(records: list[dict], order=None) -> pd.DataFrame:
    """Minutes of wall time per notebook (rows, in ``order`` when given) and task
    (columns; study-wide notebooks under "all"), summed over seeds, with totals."""
    rows = [{"notebook": r["notebook"], "task": r.get("task") or "all", "minutes": r["wall_seconds"] / 60.0}
            for r in records if "wall_seconds" in r]
    if not rows:
        return pd.DataFrame()
    t = pd.DataFrame(rows).pivot_table(index="notebook", columns="task", values="minutes", aggfunc="sum")
    cols = [c for c in TASKS if c in t.columns] + [c for c in t.columns if c not in TASKS]
    t = t[cols]
    if order:
        t = t.loc[[n for n in order if n in t.index] + [n for n in t.index if n not in order]]
    t["total"] = t.sum(axis=1)
    t.loc["total"] = t.sum(axis=0)
    return t


def runner_time(log: dict, records: list[dict] | None = None) -> dict:
    """The study's own wall time from the runner's log (``runner.json``), in one
    definition: the invocations that made today's records, each whole (a run's parts
    are the invocation that finished its record and those its bound stopped it in
    since its previous finish; an invocation interrupted in them counts). Minutes,
    invocations, their numbers of parallel jobs and the runs they finished; beside
    them, the invocations whose work no record of ``records`` keeps any more
    (``superseded``: remade since, or of runs that are gone). Without ``records``,
    every invocation counts."""
    used = log.get("invocations", [])
    if records is not None:
        kept = {records_.of(r) for r in records}
        last, since = {}, {}  # each run's finishing invocation; the invocations of its parts since the one before
        for i, inv in enumerate(used):
            for stem in inv.get("stopped") or {}:
                since.setdefault(stem, set()).add(i)
            for stem in inv.get("runs", {}):
                last[stem] = {i} | since.pop(stem, set())
        making = set().union(*(last[s] for s in kept if s in last), *(since[s] for s in kept if s in since))
        old = [inv for i, inv in enumerate(used) if i not in making]
        used = [inv for i, inv in enumerate(used) if i in making]
    else:
        old = []
    return {"minutes": sum(i["seconds"] for i in used) / 60.0, "invocations": len(used),
            "jobs": sorted({i["jobs"] for i in used}), "runs": sum(len(i["runs"]) for i in used),
            "superseded": {"minutes": sum(i["seconds"] for i in old) / 60.0, "invocations": len(old)}}


UNNAMED = "a machine the runner's log does not name"


def run_times(log: dict, records: list[dict], order=None) -> pd.DataFrame:
    """What each record's run cost, from the runner's log (``runner.json``): one row
    per notebook and kind of machine, with the runs, their wall hours and core-hours
    (hours times each run's threads, the invocation's cores over its jobs). A run's
    time is every part of it since its previous finish: the invocations its bound
    stopped it in (``stopped``) and the one that finished it, each on the machine that
    invocation names (its ``machine``; an invocation that names none, its finishing
    part on the record's own machine, the stopped parts on ``UNNAMED``). Only the runs
    of ``records`` count, each by its last finish; a run stopped and not finished
    since is a row of its own (``unfinished``). Notebooks in ``order`` when given."""

    kept = {f"{r['notebook']}-{r['task']}-s{r['seed']}" if r.get("task") else r["notebook"]: r for r in records}
    parts, finished = {}, {}
    for inv in log.get("invocations", []):
        threads = max(1, int(inv.get("cores") or 1) // max(1, int(inv.get("jobs") or 1)))
        for stem, seconds in (inv.get("stopped") or {}).items():
            parts.setdefault(stem, []).append((inv.get("machine") or UNNAMED, seconds, threads))
        for stem, seconds in inv.get("runs", {}).items():
            rec = kept.get(stem, {})
            where = inv.get("machine") or (budget.machine_kind(rec["machine"]) if "machine" in rec else UNNAMED)
            finished[stem] = parts.pop(stem, []) + [(where, seconds, threads)]  # a later finish remade the record
    rows = [{"notebook": re.sub(rf"-({'|'.join(TASKS)})-s\d+$", "", stem), "machine": where, "stem": stem,
             "hours": seconds / 3600, "core-hours": seconds * threads / 3600, "state": state}
            for state, runs in (("finished", {s: p for s, p in finished.items() if s in kept}), ("unfinished", parts))
            for stem, done in runs.items() for where, seconds, threads in done]
    if not rows:
        return pd.DataFrame(columns=["notebook", "machine", "runs", "hours", "core-hours"])
    df = pd.DataFrame(rows)
    if order:
        rank = {nb: i for i, nb in enumerate(order)}
        df = df.sort_values("notebook", key=lambda c: c.map(lambda nb: rank.get(nb, len(rank))), kind="stable")
    df.loc[df["state"] == "unfinished", "notebook"] += " (unfinished)"
    out = df.groupby(["notebook", "machine"], sort=False).agg(runs=("stem", "nunique"), hours=("hours", "sum"),
                                                              **{"core-hours": ("core-hours", "sum")}).reset_index()
    total = out.groupby("machine", sort=False)[["hours", "core-hours"]].sum().reset_index()
    total.insert(0, "notebook", "total")
    total.insert(2, "runs", [df[df["machine"] == m]["stem"].nunique() for m in total["machine"]])
    return pd.concat([out, total], ignore_index=True)


def projection(records: list[dict], root, preset: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """What the preset ``preset`` derives from (``paper`` for ``paper-dry``) would cost
    on the machine that ran these records: (per learner, per notebook), each run's
    time at the base preset's sizes by the runner's own cost model
    (``mbold.study.budget.Scale``). Per notebook, the runs' mean times the base
    preset's runs of it (its tasks times its seeds; a learner of ``budget.PER_TASK``
    once per task). A planning notebook's seconds per plan are its runs' mean (at the
    base preset's sizes already: a plan's work does not depend on the counts cut).
    Peak memory is the largest of the notebook's runs."""
    base = presets.Presets(root).base(preset)
    if base is None:
        raise ValueError(f"preset {preset!r} derives from no other preset: nothing to project")
    scale = budget.Scale(root, base)
    learners, notebooks = [], {}
    for r in records:
        nb = r["notebook"]
        if nb == "tables" or "resources" not in r:
            continue
        cost = scale.cost(r)
        learners += cost.learners
        _, _, tasks, seeds = scale.presets.load_params(base, nb, scale.study)
        row = notebooks.setdefault(nb, {"runs": [], "per_task": [], "per_plan": [], "peak_host_mb": 0.0,
                                        "peak_device_mb": None, "base_runs": len(tasks) * len(seeds),
                                        "tasks": len(tasks)})
        row["runs"].append(cost.per_run)
        row["per_task"].append(cost.per_task)
        if "seconds_per_plan" in r:
            row["per_plan"].append(r["seconds_per_plan"])
        row["peak_host_mb"] = max(row["peak_host_mb"], r["resources"]["peak_host_mb"])
        dev = r["resources"]["peak_device_mb"]
        if dev is not None:
            row["peak_device_mb"] = max(row["peak_device_mb"] or 0.0, dev)
    return pd.DataFrame(learners), _per_notebook(notebooks, base)


def _per_notebook(notebooks: dict, base: str) -> pd.DataFrame:
    """``projection``'s table per notebook, with the total."""
    rows = [{"notebook": nb, f"{base} runs": v["base_runs"], "dry runs": len(v["runs"]),
             f"{base} hours": (np.mean(v["runs"]) * v["base_runs"] + np.mean(v["per_task"]) * v["tasks"]) / 3600,
             "s per plan": float(np.mean(v["per_plan"])) if v["per_plan"] else None,
             "peak host MB": v["peak_host_mb"],
             "peak device MB": np.nan if v["peak_device_mb"] is None else v["peak_device_mb"]}
            for nb, v in notebooks.items()]
    per_nb = pd.DataFrame(rows)
    if len(per_nb):
        per_nb = pd.concat([per_nb, pd.DataFrame([{"notebook": "total", f"{base} runs": per_nb[f"{base} runs"].sum(),
                                                   "dry runs": per_nb["dry runs"].sum(),
                                                   f"{base} hours": per_nb[f"{base} hours"].sum(),
                                                   "peak host MB": per_nb["peak host MB"].max(),
                                                   "peak device MB": per_nb["peak device MB"].max()}])],
                           ignore_index=True)
    return per_nb


def machines(records: list[dict]) -> str:
    """Where the records ran, in words: each distinct device, CPU and thread count,
    with how many records ran on it where there is more than one."""
    seen = Counter(tuple(r["machine"].get(k, "?") for k in ("device", "cpu", "torch_threads"))
                   for r in records if "machine" in r)
    words = [f"{d} ({c}, {t} thread{'' if t == 1 else 's'})" for d, c, t in seen]
    if len(seen) <= 1:
        return words[0] if words else "an unknown machine"
    return "; ".join(f"{w} for {n} record{'' if n == 1 else 's'}" for w, n in zip(words, seen.values()))


def goals_played_on(records: list[dict]) -> str:
    """Which machines and compute paths played the records' goals (their
    ``goals_by_machine``: a run stopped and continued elsewhere counts each), in
    words; "" when no record says."""
    seen: Counter = Counter()
    for r in records:
        seen.update(r.get("goals_by_machine") or {})
    return "; ".join(f"{label}: {n} goal{'' if n == 1 else 's'}" for label, n in sorted(seen.items()))


def paired_outcomes(df: pd.DataFrame, a: str, b: str, task: str) -> tuple[list, list]:
    """Per seed that both methods ran on ``task`` (rows of ``outcomes``), their
    outcomes on the goals both ran, in goal order: the input of ``stats.paired``."""
    rows = df[df["task"] == task]
    got = [{r.seed: r.per_goal for r in rows[rows["method"] == m].itertuples()} for m in (a, b)]
    xs, ys = [], []
    for seed in sorted(set(got[0]) & set(got[1])):
        pa, pb = got[0][seed], got[1][seed]
        if pa is None or pb is None:
            raise ValueError(f"{a if pa is None else b} on {task} (seed {seed}): no per-goal outcomes to pair")
        goals = sorted(set(pa) & set(pb))
        xs.append([pa[g] for g in goals])
        ys.append([pb[g] for g in goals])
    return xs, ys


CLAIM = ["the paper says", "ours", "difference", "verdict", "why"]  # a claim's columns in words
CLAIM_NUMBERS = ["task", "a", "b", "d", "low", "high", "p", "paper_effect", "same"]  # and in numbers (the figure's)


def versus(df: pd.DataFrame, a: str, others, tasks=TASKS) -> pd.DataFrame:
    """``a`` against each method of ``others`` on each task: the ``claim`` "a beats
    it", paired on the goals and seeds both ran; one row per (task, method) both have,
    ``CLAIM``'s columns then ``CLAIM_NUMBERS``'s."""
    rows = [{"method": b, **c} for task in tasks for b in others if b != a
            for c in [claim(df, f"{a} beats {b}", a, b, task)] if c]
    return pd.DataFrame(rows, columns=["task", "method", *CLAIM, *CLAIM_NUMBERS[1:]])


def claim(df: pd.DataFrame, statement: str, a: str, b: str, task: str, paper_effect: float | None = None,
          same: bool = False) -> dict | None:
    """One of the paper's statements about methods ``a`` and ``b`` on ``task`` judged
    on the goals and seeds both ran (``stats.paired``, ``stats.verdict``); None where
    they share none."""
    xs, ys = paired_outcomes(df, a, b, task)
    if not any(len(x) for x in xs):
        return None
    ra, rb, d = stats.rate(xs), stats.rate(ys), stats.paired(xs, ys)
    v = stats.verdict(d, paper_effect, same)
    return {"the paper says": statement,
            "ours": f"{ra['rate']:.2f} [{ra['low']:.2f}, {ra['high']:.2f}] against {rb['rate']:.2f} "
                    f"[{rb['low']:.2f}, {rb['high']:.2f}] ({d['seeds']} x {d['goals']})",
            "difference": f"{d['difference']:+.2f} [{d['low']:+.2f}, {d['high']:+.2f}]; sign-flip {stats.p_text(d['p'])}",
            "verdict": v["verdict"], "why": v["why"],
            "task": task, "a": a, "b": b, "d": d["difference"], "low": d["low"], "high": d["high"], "p": d["p"],
            "paper_effect": paper_effect, "same": same}


VERDICT_COLOURS = {"holds": "tab:green", "does not hold": "tab:red", "inconclusive": "tab:gray"}


def statements_figure(claims: pd.DataFrame, title: str = ""):
    """The paper's statements judged (rows of ``claim`` or ``versus``: ``CLAIM`` and
    ``CLAIM_NUMBERS``), one line each: the paired difference a - b with its 95% interval,
    coloured by its verdict, the paper's own effect (a cross) where it gives one, the
    margin of "the same" shaded where the statement is one. Returns the figure."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    rows = claims.reset_index(drop=True)
    fig, ax = plt.subplots(figsize=(9, 0.32 * len(rows) + 1.4))
    for i, r in rows.iterrows():
        y = len(rows) - 1 - i
        colour = VERDICT_COLOURS.get(r["verdict"], "k")
        if r.get("same"):
            ax.fill_betweenx([y - 0.4, y + 0.4], -stats.EQUIVALENCE_MARGIN, stats.EQUIVALENCE_MARGIN,
                             color="0.9", lw=0)
        ax.plot([r["low"], r["high"]], [y, y], color=colour, lw=2.5)
        ax.plot([r["d"]], [y], "o", color=colour, ms=5)
        if r.get("paper_effect") is not None and not pd.isna(r["paper_effect"]):
            ax.plot([r["paper_effect"]], [y], "x", color="k", ms=7, mew=2)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(range(len(rows)), [f"{r['the paper says']} ({r['task']})" if r["task"] not in r["the paper says"]
                                     else r["the paper says"] for _, r in rows.iterrows()][::-1], fontsize=7)
    ax.set(xlabel="paired difference a - b in success rate (95% interval, goals resampled with their seeds)",
           xlim=(-1, 1), ylim=(-0.7, len(rows) - 0.3), title=title)
    handles = [Line2D([], [], color=c, lw=2.5, label=v) for v, c in VERDICT_COLOURS.items()] + [
        Line2D([], [], color="k", marker="x", ls="", mew=2, label="the paper's own effect")]
    ax.legend(handles=handles, fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def paper_statements(tasks=TASKS) -> list[tuple]:
    """The appendix's statements about its ablations and Visual Foresight, as ``claim``'s
    arguments after the outcomes: (statement, a, b, task, the paper's own effect, "the same")."""
    out = [("CQL raises door-sliding success (paper: 41% without, 58% with)", "MBOLD", "MBOLD without CQL",
            "door", compare.CQL_EFFECT_DOOR, False)]
    for task in tasks:
        out += [(f"{task}: rewards (1, 10) and (0, 1) do the same", "MBOLD", "MBOLD, rewards (0, 1)", task, None, True),
                (f"{task}: replanning every 6 steps slightly better than every 13", "MBOLD",
                 "MBOLD, replan every 13", task, None, False),
                (f"{task}: planning does far better than the Q-function policy", "MBOLD", "Q-function policy", task,
                 None, False)]
        if task != "reach":
            out.append((f"{task}: MBOLD beats Visual Foresight", "MBOLD", "Visual Foresight", task, None, False))
    return out


def paper_claims(all_goals: pd.DataFrame) -> pd.DataFrame:
    """Each of ``paper_statements`` the outcomes ``all_goals`` can test, judged (``claim``)."""
    rows = [c for c in (claim(all_goals, *s) for s in paper_statements()) if c]
    return pd.DataFrame(rows, columns=[*CLAIM, *CLAIM_NUMBERS])


def _pct(rate: float, low: float, high: float) -> str:
    return f"{rate:.0%} [{low:.0%}, {high:.0%}]"


def _diff(r) -> str:
    return f"{r['d']:+.2f} [{r['low']:+.2f}, {r['high']:+.2f}], {stats.p_text(r['p'])}"


def _names(names: list[str]) -> str:
    """``names`` in a sentence: "a, b and c" ("a; b and c" where a name holds a comma)."""
    sep = "; " if any("," in n for n in names) else ", "
    return names[0] if len(names) == 1 else sep.join(names[:-1]) + " and " + names[-1]


def front_sentences(records: list[dict]) -> list[str]:
    """The study's answer in a few sentences, from the records alone (the README's and
    the findings page's): MBOLD's success per task, what its paired comparisons with the
    main table's methods and the paper's statements decide, and where the planning ladder
    loses the goals."""
    all_goals = outcomes(records)
    if not len(all_goals) or "MBOLD" not in set(all_goals["method"]):
        return ["No record of MBOLD yet."]
    main = success_table(on_common_goals(all_goals)[lambda d: d["group"].isin([MAIN, REFERENCE])])
    tasks = [t for t in TASKS if t in {t for t, _ in main.columns}]
    m = main.loc["MBOLD"]
    size = ", ".join(f"{int(m[(t, 'seeds')])} x {int(m[(t, 'goals')])}" for t in tasks)
    rates = [f"{_pct(m[(t, 'mean')], m[(t, 'low')], m[(t, 'high')])} of {SPECS[t].label}'s goals" for t in tasks]
    out = ["MBOLD reaches " + (", ".join(rates[:-1]) + " and " + rates[-1] if len(rates) > 1 else rates[0])
           + f" (seeds x goals: {size}; 95% intervals, goals resampled with their seeds)."]
    others = [x for x in all_goals.loc[all_goals["group"] == MAIN, "method"].unique() if x != "MBOLD"]
    ahead = versus(all_goals, "MBOLD", others, tasks)
    for task in tasks:
        mine = ahead[ahead["task"] == task]
        parts = []
        beats = sorted(mine.loc[mine["verdict"] == "holds", "method"])
        if beats:
            parts.append(f"beats {_names(beats)}")
        for _, r in mine[mine["verdict"] == "does not hold"].iterrows():
            parts.append(f"loses to {r['method']} ({_diff(r)})")
        for _, r in mine[mine["verdict"] == "inconclusive"].iterrows():
            parts.append(f"is not told apart from {r['method']} ({_diff(r)})")
        if parts:
            out.append(f"On {SPECS[task].label} MBOLD " + "; ".join(parts) + ".")
    paper = paper_claims(all_goals)
    if len(paper):
        counts = paper["verdict"].value_counts()
        n = {v: int(counts.get(v, 0)) for v in VERDICT_COLOURS}
        text = (f"Of the paper's {len(paper)} statements these records test, {n['holds']} hold, "
                f"{n['does not hold']} {'does' if n['does not hold'] == 1 else 'do'} not and {n['inconclusive']} "
                f"{'is' if n['inconclusive'] == 1 else 'are'} inconclusive")
        failed = paper[paper["verdict"] == "does not hold"]
        if len(failed):
            text += ": " + "; ".join(f"\"{r['the paper says']}\" does not ({_diff(r)})" for _, r in failed.iterrows())
        out.append(text + ".")
    rungs = ladder_rows(records)
    if len(rungs):
        losses = []
        for task in [t for t in tasks if t in set(rungs["task"])]:
            steps = [claim(rungs, "", LADDER[0], LADDER[1], task), claim(rungs, "", LADDER[1], LADDER[2], task)]
            if all(steps):
                losses.append(f"{SPECS[task].label} {steps[0]['d']:.2f} [{steps[0]['low']:.2f}, "
                              f"{steps[0]['high']:.2f}] and {steps[1]['d']:.2f} [{steps[1]['low']:.2f}, "
                              f"{steps[1]['high']:.2f}]")
        if losses:
            out.append("Where the goals are lost (the planning ladder, paired on its goals): of the goals the planner "
                       "reaches on the true simulator with the true-state cost, the learned distance loses and then "
                       "the video model loses, on " + _names(losses) + ".")
    return out
