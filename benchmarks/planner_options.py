"""Each CEM choice that A.2 leaves open, on the first test goals of each task, one
planner seed, for one of two planners:

- ``ceiling`` (default): CEM of Table 3 with the true simulator as its model and the
  success check's own distance as its cost (``cem.SimulatorModel(render=False)``,
  ``cem.TrueCost``), what the planner can do at best;
- ``mbold``: MBOLD itself, the preset's video model and Q-distance (``--results R``
  holds the preset's a1_distance records), whose choices meet the model's errors:
  executing the single cheapest sample picks the one whose cost the model errs
  lowest on as readily as a truly good one.

The configurations:

- ``past_the_end``: textbook CEM (``cem.CLASSIC``) that always imagines 13
  steps, so late plans score states after the episode's end;
- ``classic``: the same, never imagining past the episode's last step;
- ``classic+<option>``: one of the release's choices (``planning.RELEASE``) on it;
- ``release``: all of them, ``CEMConfig``'s defaults;
- ``release-<option>``: the release's with that one choice textbook CEM's;
- ``release-600x1``: the release's with one iteration of 600 samples in place of
  Table 3's three of 200, as many imagined sequences, none refined: whether the
  model's first, widely spread samples are what it ranks best.

Each row keeps its per-goal outcomes and its paired difference from ``release`` on
the same goals (``compare.paired``), where that row is measured.

    python benchmarks/planner_options.py [--goals 20] [--tasks reach push door] [--configs NAME ...]
        [--planner ceiling|mbold] [--results R] [--preset cpu]
        ->   results/benchmarks/planner_options.json (rows of other tasks, configurations and
             planners kept)
"""
import argparse
import json
from pathlib import Path

from mbold.data.testgoals import GoalConfig, load_or_make
from mbold.planning.cem import CLASSIC, RELEASE, CEMConfig, SimulatorModel, TrueCost, run_on_goals


def configs() -> dict:
    out = {"past_the_end": {**CLASSIC, "clip_to_episode": False}, "classic": dict(CLASSIC)}
    for k, v in RELEASE.items():
        out[f"classic+{k}"] = {**CLASSIC, k: v}
    out["release"] = dict(RELEASE)
    for k, v in CLASSIC.items():
        out[f"release-{k}"] = {**RELEASE, k: v}
    out["release-600x1"] = {**RELEASE, "samples": 600, "iterations": 1}  # Table 3's 3 x 200 imagined as one draw
    return out


def planner(name: str, task: str, results_dir: str | None, preset: str):
    """(imagine, cost, observe, goals) of the planner ``name`` on ``task``."""
    if name == "ceiling":
        sim = SimulatorModel(task, render=False)
        return sim.imagine, TrueCost(task), sim.observe, load_or_make(GoalConfig(task=task))
    if results_dir is None:
        raise SystemExit("planner_options.py: --planner mbold needs --results, the preset's results folder")
    from mbold.report import bench

    nb, qdist, vid = bench.preset_mbold(task, preset, results_dir)
    return vid.imagine, qdist.cost, None, nb.goals


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--goals", type=int, default=20)
    ap.add_argument("--tasks", nargs="+", default=["reach", "push", "door"])
    ap.add_argument("--configs", nargs="+", choices=list(configs()), default=list(configs()))
    ap.add_argument("--planner", choices=("ceiling", "mbold"), default="ceiling")
    ap.add_argument("--results", default=None, help="with --planner mbold: the preset's results folder (like results/cpu)")
    ap.add_argument("--preset", default="cpu", help="with --planner mbold: whose video model and Q-distance")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1]
                                         / "results/benchmarks/planner_options.json"))
    args = ap.parse_args()
    from mbold.report import bench
    from mbold.core import cache
    from mbold.analysis import compare

    rows = []
    for task in args.tasks:
        imagine, cost, observe, goals = planner(args.planner, task, args.results, args.preset)
        for name, opts in configs().items():
            if name not in args.configs:
                continue
            out = run_on_goals(task, imagine, cost, goals, CEMConfig(**opts), seed=0, limit=args.goals,
                               observe=observe)
            row = {"task": task, "config": name, "planner": args.planner,
                   **{k: out[k] for k in ("success_rate", "n_goals", "mean_final_distance", "seconds_per_plan")},
                   "per_goal": [bool(r["success"]) for r in out["per_goal"]]}
            if "success_rate_every_box" in out:
                row["success_rate_every_box"] = out["success_rate_every_box"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = Path(args.out)  # rows of other tasks, configurations and planners measured before are kept
    old = json.loads(out.read_text()) if out.exists() else {}
    if old.get("goals", args.goals) == args.goals:
        key = lambda r: (r["task"], r["config"], r.get("planner", "ceiling"))  # noqa: E731
        done = {key(r) for r in rows}
        rows = [r for r in old.get("rows", []) if key(r) not in done] + rows
    for r in rows:  # each against the release's CEM, on the same goals, where both kept their outcomes
        base = next((b for b in rows if b["task"] == r["task"] and b["config"] == "release"
                     and b.get("planner", "ceiling") == r.get("planner", "ceiling")), None)
        if r["config"] != "release" and base and "per_goal" in r and "per_goal" in base:
            r["against_release"] = compare.paired([{"success": s} for s in r["per_goal"]],
                                                  [{"success": s} for s in base["per_goal"]])
    names = {r["config"] for r in rows}
    cache.atomic_write_json(out, {"goals": args.goals, "rows": rows,
                                  "configs": {k: v for k, v in configs().items() if k in names},
                                  "machine": bench.machine()})


if __name__ == "__main__":
    main()
