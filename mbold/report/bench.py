"""Helpers shared by the scripts in ``benchmarks/``: timing and the JSON they write."""
from __future__ import annotations

import json
import os
import platform
import subprocess
import time

from mbold.analysis import stats
from mbold.core import cache, context
from mbold.distances import qfunction
from mbold.planning import video
from mbold.study.session import Session


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform()}


def best_of(fn, repeats: int = 5, number: int = 1) -> float:
    """Smallest mean wall time of ``number`` calls, over ``repeats`` rounds (s)."""
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t) / number)
    return best


def peak_gflops(dtype=None, repeats: int = 5, n: int = 2048) -> float:
    """This core's practical peak: GFLOP/s of an n x n matrix product in torch, in
    ``dtype`` (float32 by default), with torch's current thread count."""
    import torch

    a, b = torch.rand(n, n, dtype=dtype), torch.rand(n, n, dtype=dtype)
    a @ b
    return 2 * n ** 3 / best_of(lambda: a @ b, repeats) / 1e9


def launch(cmd: list[str], n: int = 1, what: str = "worker") -> list:
    """Run ``n`` copies of ``cmd`` at once (a benchmark's worker processes); each
    prints its result as JSON on its last line."""

    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(n)]
    out = [p.communicate()[0] for p in procs]
    if any(p.returncode for p in procs):
        raise RuntimeError(f"a {what} failed: {out}")
    return [json.loads(o.strip().splitlines()[-1]) for o in out]


def preset_mbold(task: str, preset: str, results_dir: str, seed: int = 0):
    """MBOLD's parts as a preset's a2 notebook plans with them, for a benchmark: the
    notebook session (dataset, goals, settings), the Q-distance its a1_distance record
    in ``results_dir`` trained (seed ``seed``) and the preset's video model (seed 0),
    both from the cache or trained."""
    nb = Session("a2_mpc", task, seed, preset, results_dir)
    qdist, _ = qfunction.fit(task, nb.dataset, qfunction.QConfig(**nb.read("a1_distance")["config"]), seed=seed)
    with context.using(progress=False):
        vid, _ = video.fit(nb.dataset, nb.config("video_model"), seed=0)
    return nb, qdist, vid


PLANNERS = {"mbold": "MBOLD (video model + Q-distance)", "visual_foresight": "Visual Foresight (video model + pixels)",
            "simulator": "simulator rung (MuJoCo + render + Q-distance)"}


def plan_table(record: dict, source: str = "results/benchmarks/plan.json") -> str:
    """``benchmarks/plan.py``'s record as a Markdown table: per precision path and
    planner, seconds per replanning step, the torch FLOPs and the rate against the peak."""
    m = record["machine"]
    lines = [f"Measured on {m['cpu']} ({m['cores']} cores; one thread beside a busy one), `{source}`:", "",
             "| path | planner | s per plan | of which model | GFLOP per plan | GFLOP/s | of peak |",
             "|---|---|---|---|---|---|---|"]
    for path, r in record["paths"].items():
        name = f"{path} ({r['inference_dtype']}, peak {r['peak_gflops']:.0f} GFLOP/s)"
        rows = {**{k: (v, r["planners"][k]) for k, v in PLANNERS.items()},
                "paper": ("MBOLD, paper preset's video model", r["paper_model"])}
        for label, p in rows.values():
            lines.append(f"| {name} | {label} | {p['s']:.2f} | {p['model_s']:.2f} | {p['gflop']:.0f} "
                         f"| {p['gflops']:.1f} | {p['of_peak']:.0%} |")
    return "\n".join(lines) + "\n"


def video_candidates_table(record: dict, source: str = "results/benchmarks/video_candidates.json") -> str:
    """``benchmarks/video_candidates.py``'s record as a Markdown table: per task and
    candidate video model, MBOLD's and Visual Foresight's success with their Wilson
    intervals, MBOLD's paired differences from the first candidate's MBOLD and from
    Visual Foresight, how the model ranks CEM's samples, its last step's PSNR and
    closed-loop validation L1, and what it costs."""
    def rate(per_goal):
        r = stats.rate([per_goal])
        return f"{r['rate']:.2f} [{r['low']:.2f}, {r['high']:.2f}]"

    def diff(d):  # a benchmark of older code keeps McNemar's p: on one seed, the sign-flip test's
        return (f"{d['difference']:+.2f} [{d['low']:+.2f}, {d['high']:+.2f}], p = {d.get('p', d.get('mcnemar_p')):.2g}"
                if d else "—")

    m = record["machine"]
    lines = [f"Measured on {m['cpu']} ({m['cores']} cores, one task per core), `{source}`:", "",
             "| task | video model | MBOLD | MBOLD - the first | Visual Foresight | MBOLD - Visual Foresight | "
             "ranking Spearman | best among the simulator's 10 best | PSNR at +13 (copy) | closed-loop val L1 | "
             "training min | s per plan |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(record["rows"], key=lambda r: (r["task"], bool(r["overrides"]), r["config"]["iterations"],
                                                   r["candidate"])):  # the preset's first
        q, val = r["ranking"]["learned distance"], r["validation_curve"]["l1"]
        what = ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}"
                         for k, v in r["overrides"].items()) or "the preset's"
        lines.append(f"| {r['task']} | {r['candidate']} ({what}) | {rate(r['per_goal'])} ({r['n_goals']}) | "
                     f"{diff(r.get('against_first'))} | {rate(r['visual_foresight']['per_goal'])} | "
                     f"{diff(r.get('mbold_against_visual_foresight'))} | {q['mean_spearman']:.2f} | "
                     f"{q['best_in_top_rate']:.0%} of {q['starts']} | {r['psnr'][-1]:.1f} ({r['psnr_copy'][-1]:.1f}) | "
                     f"{f'{val[-1]:.4f}' if val else '—'} | {r['train_seconds'] / 60:.0f} | "
                     f"{r['seconds_per_plan']:.2f} |")
    return "\n".join(lines) + "\n"


def planning_audit_table(record: dict, source: str = "results/benchmarks/planning_audit.json") -> str:
    """``benchmarks/planning_audit.py``'s record as a Markdown table: per task, MBOLD's
    success with its Wilson interval and, over the calls its planner made to the video
    model, per CEM iteration (the last one's pick is executed): the Spearman
    correlation of the imagined and the real costs, how often the sample the model
    scored cheapest was among the simulator's cheapest, and its median rank; that
    rate again per replanning step and by the episode's outcome."""
    def top(d):
        return f"{d['best_in_top_rate']:.0%}" if d.get("calls") else "—"

    def each(values, fmt):
        return " / ".join(fmt(v) for v in values)

    rows = sorted(record["rows"], key=lambda r: r["task"])
    steps = sorted({int(t) for r in rows for t in r["by_step"]})
    k, n = (rows[0]["top"], rows[0]["samples"]) if rows else (10, 200)
    lines = [f"Measured on {record['machine']['cpu']}, `{source}`:", "",
             f"| task | MBOLD | calls | Spearman, CEM iteration 1 / 2 / 3 | pick among the simulator's {k} cheapest, "
             f"iteration 1 / 2 / 3 | its median rank of {n}, iteration 1 / 2 / 3 | pick among the {k} cheapest, by "
             f"step {' / '.join(map(str, steps))} | in reached / missed episodes |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        rate, it = stats.rate([[bool(g["success"]) for g in r["per_goal"]]]), list(r["by_iteration"].values())
        spearman = each(it, lambda v: f"{v['mean_spearman']:.2f}")
        rank = each(it, lambda v: f"{v['median_rank']:.0f}")
        by_step = each((r["by_step"].get(str(t), {}) for t in steps), top)
        lines.append(f"| {r['task']} | {rate['rate']:.2f} [{rate['low']:.2f}, {rate['high']:.2f}] ({r['n_goals']}) | "
                     f"{r['all']['calls']} | {spearman} | {each(it, top)} | {rank} | {by_step} | "
                     f"{top(r['by_outcome']['reached'])} / {top(r['by_outcome']['missed'])} |")
    return "\n".join(lines) + "\n"


def calibration_table(record: dict, source: str) -> str:
    """``python -m mbold.analysis.calibration``'s findings: per number of seeds, how often
    the rule decides a difference that is not there and how often the interval covers one
    that is."""
    s = record["settings"]
    lines = [f"Measured on {record['machine']['cpu']} in {record['seconds']:.0f} s, `{source}` "
             f"({s['trials']:,} simulated studies per row, {s['goals']} goals, a true difference of "
             f"{record['true_difference']:.3f}):", "",
             "| seeds | a difference decided where there is none | the true difference covered | mean interval width |",
             "|---|---|---|---|"]
    lines += [f"| {r['seeds']} | {r['false_decisions']:.1%} | {r['coverage']:.1%} | {r['mean_width']:.3f} |"
              for r in record["rows"]]
    return "\n".join(lines) + "\n"


def planner_options_table(record: dict, source: str = "results/benchmarks/planner_options.json") -> str:
    """``benchmarks/planner_options.py``'s record as a Markdown table: per planner (the true
    simulator with the true-state cost, or MBOLD's models), CEM variant and task, the share
    of the first test goals reached."""
    m, n = record["machine"], record["goals"]
    tasks = [t for t in ("reach", "push", "door") if any(r["task"] == t for r in record["rows"])]
    lines = [f"Measured on {m['cpu']}, the first {n} test goals of each task, one planner seed, `{source}`:", "",
             f"| planner | CEM | {' | '.join(tasks)} |", "|---|---|" + "---|" * len(tasks)]
    names = {None: "true simulator, true-state cost", "mbold": "MBOLD's video model and Q-distance"}
    for planner, label in names.items():
        mine = [r for r in record["rows"] if r.get("planner") == planner]
        for config in dict.fromkeys(r["config"] for r in mine):
            got = {r["task"]: r["success_rate"] for r in mine if r["config"] == config}
            cells = [f"{got[t]:.2f}" if t in got else "—" for t in tasks]
            lines.append(f"| {label} | {config} | {' | '.join(cells)} |")
    told = "; ".join(f"`{name}`: " + ", ".join(f"{k} {v}" for k, v in cfg.items())
                     for name, cfg in record["configs"].items())
    return "\n".join(lines) + f"\n\nEach variant's `CEMConfig` fields, over Table 3's: {told}.\n"


TABLES = {"plan": plan_table, "video_candidates": video_candidates_table, "planning_audit": planning_audit_table,
          "calibration": calibration_table, "planner_options": planner_options_table}
"""Benchmark name (``results/benchmarks/<name>.json``) -> its table, as the website
shows it (``docs/build.py``)."""


def write(path, ours: float, baseline: float, unit: str, higher_is_better: bool = False,
          **extra) -> dict:
    """``ratio`` says how many times better ours is: baseline / ours for costs,
    ours / baseline for rates (``higher_is_better``)."""
    ratio = ours / baseline if higher_is_better else baseline / ours
    record = {"ours": ours, "baseline": baseline, "unit": unit, "ratio": ratio,
              "higher_is_better": higher_is_better, "machine": machine(), **extra}
    cache.atomic_write_json(path, record)
    return record
