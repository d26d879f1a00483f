"""Why a planner with the video model misses goals that the same planner with the
true simulator reaches (the ladder's rungs (iii) and (ii)): MBOLD's episodes on one
preset's first ``--goals`` test goals (20 by default), each call the planner makes to the video model
audited against the simulator (``cem.audit_on_goals``). Per task: the
episodes' outcomes (the same as MBOLD's unaudited run), and, per CEM iteration, per
replanning step and by outcome, the Spearman correlation of the learned distance on
the imagined and on the real final frames of the planner's samples, how often the
sample the model scores cheapest is among the simulator's 10 cheapest (5% by
chance), its median rank under the simulator and its regret in the learned
distance.

    python benchmarks/planning_audit.py --results R [--preset cpu] [--tasks push door]
        [--goals N]   ->   results/benchmarks/planning_audit.json
        (R holds the preset's a1_distance records; rows of other tasks kept, so one
        process per task can run beside another)
"""
import argparse
import dataclasses
import json
import time
from pathlib import Path

import mbold  # noqa: F401  (before torch: its thread settings)

ROOT = Path(__file__).resolve().parents[1]


def audit(task: str, preset: str, results_dir: str, seed: int, goals: int) -> dict:
    from mbold.report import bench
    from mbold.envs import make
    from mbold.planning.cem import audit_on_goals

    nb, qdist, vid = bench.preset_mbold(task, preset, results_dir, seed)
    env, t0 = make(task), time.perf_counter()
    out = audit_on_goals(task, vid.imagine, qdist.cost, nb.goals, nb.config("planner"), seed=seed,
                         limit=goals, env=env)
    env.close()
    return {"task": task, "preset": preset, "seed": seed, "video_model": dataclasses.asdict(vid.cfg),
            "seconds": time.perf_counter() - t0, **out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", required=True, help="the preset's results folder (like results/cpu), holding its a1_distance records")
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--tasks", nargs="+", default=["push", "door"])
    ap.add_argument("--goals", type=int, default=20, help="the test goals audited (the first ones)")
    ap.add_argument("--seed", type=int, default=0, help="the Q-distance's and the planner's seed")
    ap.add_argument("--out", default=str(ROOT / "results/benchmarks/planning_audit.json"))
    args = ap.parse_args()
    from filelock import FileLock

    from mbold.report import bench
    from mbold.core import cache
    from mbold.analysis import compare

    out = Path(args.out)
    for task in args.tasks:
        row = audit(task, args.preset, args.results, args.seed, args.goals)
        with FileLock(str(out) + ".lock"):  # one process per task may write here at once
            doc = json.loads(out.read_text()) if out.exists() else {}
            rows = {r["task"]: r for r in doc.get("rows", [])}
            rows[task] = row
            cache.atomic_write_text(out, json.dumps({"machine": bench.machine(), "rows": list(rows.values())},
                                                    indent=1, default=float))
        a, it = row["all"], row["by_iteration"]
        print(f"{task}: MBOLD {compare.rate(row['per_goal'])} of {row['n_goals']}; over {a['calls']} calls, Spearman "
              f"{a['mean_spearman']:.2f}, the model's pick among the simulator's {row['top']} cheapest "
              f"{a['best_in_top_rate']:.0%} (by iteration: "
              + ", ".join(f"{v['best_in_top_rate']:.0%}" for v in it.values())
              + f"), median rank {a['median_rank']:.0f} of {row['samples']}; {row['seconds']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
