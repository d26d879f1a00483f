"""The study's tables, built from the records of one preset.

Every record says how a method did on one task and seed. ``outcomes`` turns the
records into one row per (method, task, seed) with the success rate and the
number of goals; ``on_common_goals`` scores every row of a task on the goals all
its methods were evaluated on (the cpu preset plans on the first 20 of the 100
test goals, the policies act on all of them); ``success_table`` gives per method
and task the mean and standard deviation over seeds, with the number of seeds and
goals. A method without a record for a task is missing there (NaN), never 0.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

# the groups a method belongs to, in the order the tables list them
MAIN, REFERENCE, ABLATION, DIAGNOSTIC = "main", "reference", "ablation", "diagnostic"


def _summary(d: dict) -> dict:
    per_goal = d.get("per_goal")
    return {"success_rate": d["success_rate"], "n_goals": d["n_goals"],
            "per_goal": {g["goal"]: bool(g["success"]) for g in per_goal} if per_goal else None}


def mbold_run(a2_record: dict) -> dict:
    """MBOLD's own run in an a2 record: the one that replans as the planner's settings
    say (the others are the replanning ablation)."""
    return next(run for run in a2_record["runs"].values() if run["execute"] == a2_record["planner"]["execute"])


def record_outcomes(rec: dict) -> list[dict]:
    """(method, group, success_rate, n_goals) of every controller a record evaluated."""
    nb, out = rec.get("notebook"), []

    def add(method, group, d):
        if d is not None:
            out.append({"method": method, "group": group, **_summary(d)})

    if nb == "a3_environments":
        add("no-op", REFERENCE, rec["controllers"]["noop"])
        add("scripted (true state)", REFERENCE, rec["controllers"]["scripted"])
    elif nb == "a2_mpc":
        for run in rec["runs"].values():
            main = run is mbold_run(rec)
            add("MBOLD" if main else f"MBOLD, replan every {run['execute']}", MAIN if main else ABLATION, run)
        if rec.get("ladder"):
            add("true simulator, true-state cost (the planner's ceiling)", DIAGNOSTIC,
                rec["ladder"]["simulator_true_cost"])
            add("MBOLD, true simulator as model", DIAGNOSTIC, rec["ladder"]["simulator_learned_distance"])
    elif nb == "b5_visual_foresight":
        add("Visual Foresight", MAIN, rec)
    elif nb == "b3_gcbc":
        add("GCBC", MAIN, rec)
    elif nb == "b4_sorb":
        add("SoRB", MAIN, rec)
    elif nb == "b1_rig":
        add("RIG", MAIN, rec)
    elif nb == "b2_dreamer":
        for reward, run in rec["runs"].items():
            add("Dreamer" if reward == "pixel_mse" else "Dreamer, end-effector reward", MAIN, run)
    elif nb == "c1_vae_distance":
        add("VAE distance", ABLATION, rec)
    elif nb == "c2_temporal_distance":
        add("temporal distance regression", ABLATION, rec)
    elif nb == "c3_q_policy":
        add("Q-function policy", ABLATION, rec["runs"]["q_policy"])
        add("MBOLD's actor as policy", ABLATION, rec["runs"]["mbold_actor"])
    elif nb == "a1_ablations":
        names = {"no_cql": "MBOLD without CQL", "rewards_0_1": "MBOLD, rewards (0, 1)"}
        for k, run in rec["runs"].items():
            add(names.get(k, f"MBOLD, {k}"), ABLATION, run)
    return out


def outcomes(records: list[dict]) -> pd.DataFrame:
    """One row per (method, task, seed) of every record."""
    rows = [{**o, "task": r["task"], "seed": r["seed"], "notebook": r["notebook"]}
            for r in records for o in record_outcomes(r)]
    cols = ["method", "group", "task", "seed", "success_rate", "n_goals", "notebook", "per_goal"]
    return pd.DataFrame(rows, columns=cols)


def on_common_goals(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with each task's rows scored on the first n test goals, n the fewest
    any method of the task was evaluated on (the diagnostics, such as the planning
    ladder on a few goals, do not count, and keep their own), from the rows'
    per-goal outcomes, so that every method of a task is compared on the same goals.
    A row evaluated on more goals without per-goal outcomes cannot be re-scored: an
    error names it."""
    out = df.copy()
    fewest = df[df["group"] != DIAGNOSTIC].groupby("task")["n_goals"].min()
    for task, n in fewest.items():
        for i, row in df[(df["task"] == task) & (df["n_goals"] > n)].iterrows():
            if not row["per_goal"] or any(g not in row["per_goal"] for g in range(n)):
                raise ValueError(f"{row['method']} on {task} (seed {row['seed']}, {row['notebook']}): "
                                 f"{row['n_goals']} goals without the per-goal outcomes of the first {n}")
            out.at[i, "success_rate"] = float(np.mean([row["per_goal"][g] for g in range(n)]))
            out.at[i, "n_goals"] = n
    return out


def success_table(df: pd.DataFrame, tasks=("reach", "push", "door")) -> pd.DataFrame:
    """Per method (rows) and task: mean and std over seeds of the success rate, the
    number of seeds and of goals per seed (columns ``(task, stat)``). The std of a
    single seed is NaN."""
    g = df.groupby(["method", "task"])
    stats = pd.DataFrame({"mean": g["success_rate"].mean(), "std": g["success_rate"].std(ddof=1),
                          "seeds": g["seed"].nunique(), "goals": g["n_goals"].min()})
    wide = stats.unstack("task")
    wide.columns = wide.columns.swaplevel(0, 1)
    order = [(t, s) for t in tasks for s in ("mean", "std", "seeds", "goals")]
    wide = wide.reindex(columns=pd.MultiIndex.from_tuples(order))
    groups = df.drop_duplicates("method").set_index("method")["group"]
    rank = {MAIN: 0, REFERENCE: 1, ABLATION: 2, DIAGNOSTIC: 3}
    return wide.loc[sorted(wide.index, key=lambda m: (rank.get(groups[m], 9), m))]


def cell(mean: float, std: float, seeds, goals) -> str:
    """'0.57 ± 0.05 (3 x 100)', '0.57 (1 x 30)' for one seed, '—' when missing."""
    if mean is None or np.isnan(mean):
        return "—"
    spread = "" if std is None or np.isnan(std) else f" ± {std:.2f}"
    return f"{mean:.2f}{spread} ({int(seeds)} x {int(goals)})"


def markdown(table: pd.DataFrame) -> str:
    """A success table as Markdown: one column per task, cells from ``cell``."""
    tasks = list(dict.fromkeys(t for t, _ in table.columns))
    lines = ["| method | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for method, row in table.iterrows():
        cells = [cell(row[(t, "mean")], row[(t, "std")], row[(t, "seeds")], row[(t, "goals")]) for t in tasks]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def diagnostics_table(records: list[dict]) -> pd.DataFrame:
    """Per (cost, task, seed): the distance diagnostics (Spearman against steps, AUC
    of future against negative goals) of every learned cost, and per (task, seed)
    the video model's mean PSNR against the copy baseline and the planner's time."""
    rows = []
    for r in records:
        nb, base = r.get("notebook"), {"task": r.get("task"), "seed": r.get("seed")}
        diags = []
        if nb == "a1_distance":
            diags = [("MBOLD Q-distance", r["diagnostics"])]
        elif nb in ("b4_sorb", "c1_vae_distance", "c2_temporal_distance", "c3_q_policy"):
            name = {"b4_sorb": "SoRB distributional Q", "c1_vae_distance": "VAE distance",
                    "c2_temporal_distance": "temporal distance regression", "c3_q_policy": "random-shooting Q"}[nb]
            diags = [(name, r["diagnostics"])]
        elif nb == "a1_ablations":
            diags = [(f"Q-distance, {k}", run["diagnostics"]) for k, run in r["runs"].items()]
        for name, d in diags:
            rows.append({**base, "cost": name, "spearman": d["spearman"], "auc": d["auc_future_vs_negative"],
                         "spearman_hand_distance": d.get("spearman_hand_distance")})
        if nb == "a2_mpc":
            v = r["video"]
            rows.append({**base, "cost": "video model", "psnr": float(np.mean(v["psnr"])),
                         "psnr_copy": float(np.mean(v["psnr_copy"])), "psnr_step13": v["psnr"][-1],
                         "psnr_copy_step13": v["psnr_copy"][-1], "seconds_per_plan": r["seconds_per_plan"]})
    return pd.DataFrame(rows)


LADDER = ("(i) true simulator, true-state cost", "(ii) true simulator, learned distance",
          "(iii) video model, learned distance (MBOLD)", "(iv) video model, pixel cost (Visual Foresight)")


def ladder_table(records: list[dict]) -> pd.DataFrame:
    """Per task and seed, the planning ladder on the a2 record's ladder goals: the
    success rate of each rung (rows of ``LADDER``; (iv) from the b5 record's runs on
    the same goals). A rung without a record is NaN."""
    b5 = {(r["task"], r["seed"]): r for r in records if r.get("notebook") == "b5_visual_foresight"}
    rows = []
    for r in records:
        if r.get("notebook") != "a2_mpc" or not r.get("ladder"):
            continue
        lad, n = r["ladder"], r["ladder"]["goals"]
        vf = b5.get((r["task"], r["seed"]))
        rates = [lad["simulator_true_cost"]["success_rate"], lad["simulator_learned_distance"]["success_rate"],
                 float(np.mean([g["success"] for g in mbold_run(r)["per_goal"][:n]])),
                 float(np.mean([g["success"] for g in vf["per_goal"][:n]])) if vf and len(vf["per_goal"]) >= n
                 else float("nan")]
        rows += [{"task": r["task"], "seed": r["seed"], "goals": n, "rung": rung, "success_rate": v}
                 for rung, v in zip(LADDER, rates)]
    if not rows:
        return pd.DataFrame()
    t = pd.DataFrame(rows).pivot_table(index="rung", columns="task", values="success_rate", aggfunc="mean")
    return t.reindex([x for x in LADDER if x in t.index])[[c for c in ("reach", "push", "door") if c in t.columns]]


def ladder_sentence(task: str, ladder: dict) -> str:
    """Which rung of an a2 record's ladder (i)-(iii) loses the most goals, in words."""
    n = ladder["goals"]
    i, ii, iii = (ladder[k]["success_rate"] for k in ("simulator_true_cost", "simulator_learned_distance",
                                                        "video_learned_distance"))
    said = (f"On the first {n} {task} goals the planner's ceiling (true simulator, true-state cost) reaches {i:.0%}, "
            f"the true simulator with the learned distance {ii:.0%}, MBOLD (video model, learned distance) {iii:.0%}")
    losses = {"the planner itself": 1.0 - i, "the learned distance": i - ii, "the video model": ii - iii}
    stage, lost = max(losses.items(), key=lambda kv: kv[1])
    return said + (f": {stage} loses the most ({lost:.0%} of the goals)." if lost > 0 else ": no stage loses goals.")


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


# the learned model whose training curve a notebook's record keeps
_CURVES = {"a1_distance": "MBOLD Q-distance", "a2_mpc": "video model", "b3_gcbc": "GCBC",
           "b4_sorb": "SoRB distributional Q", "b1_rig": "RIG soft Q (critic loss)",
           "b2_dreamer": "Dreamer world model",
           "c1_vae_distance": "VAE distance", "c2_temporal_distance": "temporal distance regression",
           "c3_q_policy": "random-shooting Q"}
CURVE_MODELS = list(_CURVES.values())  # the order the figure shows them in


def learning_curves(records: list[dict]) -> pd.DataFrame:
    """One row per point of every learning curve the records keep (``train.curve``):
    model, task, seed, metric, update, value."""
    rows = []
    for r in records:
        nb = r.get("notebook")
        if nb == "a2_mpc":
            curves = [(_CURVES[nb], r["video"].get("learning_curve"))]
        elif nb == "a1_ablations":
            curves = [(f"Q-distance, {k}", run.get("learning_curve")) for k, run in r["runs"].items()]
        elif nb in _CURVES:
            curves = [(_CURVES[nb], r.get("learning_curve"))]
        else:
            curves = []
        if nb == "a1_distance" and r.get("diagnostics_curve"):  # validation Spearman along training
            curves.append((f"{_CURVES[nb]}, validation", r["diagnostics_curve"]["spearman"]))
        for model, c in curves:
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
    cols = [c for c in ("reach", "push", "door") if c in t.columns] + [c for c in t.columns
                                                                     if c not in ("reach", "push", "door")]
    t = t[cols]
    if order:
        t = t.loc[[n for n in order if n in t.index] + [n for n in t.index if n not in order]]
    t["total"] = t.sum(axis=1)
    t.loc["total"] = t.sum(axis=0)
    return t


def runner_time(log: dict) -> dict:
    """The study's own wall time from the runner's log (``runner.json``): minutes
    summed over its invocations (a study resumed after an interruption took all of
    them, the interrupted ones included), the runs they finished, their numbers of
    parallel jobs."""
    used = log.get("invocations", [])
    return {"minutes": sum(i["seconds"] for i in used) / 60.0, "invocations": len(used),
            "jobs": sorted({i["jobs"] for i in used}), "runs": sum(len(i["runs"]) for i in used)}


def beside_mbold(label: str, task: str, ours: dict, mbold: dict, diag: dict | None = None,
                 mbold_diag: dict | None = None, paper_has_mbold_ahead: bool = True) -> str:
    """One sentence setting a method's success (``evaluate.summarise`` of the goals
    MBOLD planned for) beside MBOLD's, and, for a learned cost, its A.1 diagnostics
    beside the Q-distance's; it ends with whether MBOLD is ahead (as in the paper,
    where the paper has it so)."""
    m, o = mbold["success_rate"], ours["success_rate"]
    said = f"On the same {ours['n_goals']} {task} goals {label} reaches {o:.0%}, MBOLD {m:.0%}"
    if diag is not None and mbold_diag is not None:
        said += (f"; Spearman {diag['spearman']:.2f} against {mbold_diag['spearman']:.2f}, AUC against negatives "
                 f"{diag['auc_future_vs_negative']:.2f} against {mbold_diag['auc_future_vs_negative']:.2f}")
    ahead = ". MBOLD ahead, as in the paper: " if paper_has_mbold_ahead else ". MBOLD ahead: "
    return said + ahead + ("yes." if m > o else "no: a tie." if m == o else "no.")


def policy_table(results_dir, task: str, seed: int, dataset_seed: int, runs: dict) -> tuple[pd.DataFrame, dict]:
    """A notebook's policies beside the references on the test goals: each of ``runs``
    (name -> per-goal rows of ``mbold.evaluate``) on all goals and on the goals MBOLD
    planned for, the a3 notebook's reference controllers, and MBOLD (the a2 record).
    Returns (the table, MBOLD's summary)."""
    from mbold import results
    from mbold.evaluate import summarise

    a3 = results.read_record(results_dir, "a3_environments", task, dataset_seed)
    mbold = summarise(mbold_run(results.read_record(results_dir, "a2_mpc", task, seed))["per_goal"])
    table = pd.DataFrame({name: summarise(rows) for name, rows in runs.items()}).T
    for ctrl, o in a3["controllers"].items():
        table.loc[f"{ctrl} (a3)"] = pd.Series(summarise(o["per_goal"]))
    for name, rows in runs.items():
        table.loc[f"{name} (MBOLD's goals)"] = pd.Series(summarise(rows[:mbold["n_goals"]]))
    table.loc["mbold (a2)"] = pd.Series(mbold)
    return table, mbold
