"""The planner's ceiling under each CEM choice that A.2 leaves open: CEM of Table 3
with the true simulator as its model and the success check's own distance as its
cost (``planning.SimulatorModel(render=False)``, ``planning.TrueCost``), on the
first test goals of each task, one planner seed. The configurations:

- ``past_the_end``: textbook CEM (``planning.CLASSIC``) that always imagines 13
  steps, so late plans score states after the episode's end;
- ``classic``: the same, never imagining past the episode's last step;
- ``classic+<option>``: one of the release's choices (``planning.RELEASE``) on it;
- ``release``: all of them, ``CEMConfig``'s defaults.

    python benchmarks/planner_options.py [--goals 20] [--tasks reach push door] [--configs NAME ...]
        ->   results/benchmarks/planner_options.json (rows of other tasks and configurations kept)
"""
import argparse
import json
from pathlib import Path

from mbold.envs.testgoals import GoalConfig, load_or_make
from mbold.planning import CLASSIC, RELEASE, CEMConfig, SimulatorModel, TrueCost, run_on_goals


def configs() -> dict:
    out = {"past_the_end": {**CLASSIC, "clip_to_episode": False}, "classic": dict(CLASSIC)}
    for k, v in RELEASE.items():
        out[f"classic+{k}"] = {**CLASSIC, k: v}
    out["release"] = dict(RELEASE)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--goals", type=int, default=20)
    ap.add_argument("--tasks", nargs="+", default=["reach", "push", "door"])
    ap.add_argument("--configs", nargs="+", choices=list(configs()), default=list(configs()))
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1]
                                         / "results/benchmarks/planner_options.json"))
    args = ap.parse_args()
    from mbold import bench, cache

    rows = []
    for task in args.tasks:
        goals = load_or_make(GoalConfig(task=task))  # the study's 100 test goals; the first --goals of them
        for name, opts in configs().items():
            if name not in args.configs:
                continue
            sim = SimulatorModel(task, render=False)
            out = run_on_goals(task, sim.imagine, TrueCost(task), goals, CEMConfig(**opts), seed=0,
                               limit=args.goals, observe=sim.observe)
            row = {"task": task, "config": name, **{k: out[k] for k in ("success_rate", "n_goals",
                                                                          "mean_final_distance", "seconds_per_plan")}}
            if "success_rate_every_box" in out:
                row["success_rate_every_box"] = out["success_rate_every_box"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = Path(args.out)  # rows of other tasks and configurations measured before are kept
    old = json.loads(out.read_text()) if out.exists() else {}
    if old.get("goals", args.goals) == args.goals:
        done = {(r["task"], r["config"]) for r in rows}
        rows = [r for r in old.get("rows", []) if (r["task"], r["config"]) not in done] + rows
    names = {r["config"] for r in rows}
    cache.atomic_write_json(out, {"goals": args.goals, "rows": rows,
                                  "configs": {k: v for k, v in configs().items() if k in names},
                                  "machine": bench.machine()})


if __name__ == "__main__":
    main()
