"""Video-model candidates for A.2, judged by what planning needs: on one preset's
dataset, test goals and Q-distance (its a1 records must be in ``--results``), each
candidate is a set of ``VideoConfig`` fields laid over the preset's ``video_model``
and is measured, per task, by

- its closed-loop validation curve (``video.closed_loop`` every ``validate_every``
  updates) and its PSNR and SSIM per predicted step (``video.evaluate_prediction``);
- how it ranks CEM's samples against the simulator (``cem.ranking_agreement``,
  the preset's ``ranking_starts`` validation start states);
- MBOLD and Visual Foresight with it on the first ``--goals`` test goals (20 by
  default): success with its Wilson interval, the paired difference of MBOLD
  against the first candidate's MBOLD and against Visual Foresight with the same
  model, on the same goals; and what it costs: training seconds, seconds per plan,
  parameters.

A candidate that only trains longer than one already trained (every other field the
same) resumes from that one's final state instead of training from scratch: the
learning rate is constant and the sampling schedule depends on the update count
alone, so the result is the run a longer training from scratch makes.

    python benchmarks/video_candidates.py --results R [--preset cpu] [--tasks push door]
        [--candidates NAME ...]   ->   results/benchmarks/video_candidates.json
        (every model trained first, then each measured in the order given; rows of
        other tasks and candidates kept; written after each row, so one process per
        task can run beside another)
"""
import argparse
import dataclasses
import json
import time
from pathlib import Path

import mbold  # noqa: F401  (before torch: its thread settings)

CANDIDATES = {
    "preset": {},  # the preset's video model as params/<preset>/a2_mpc.yaml has it
    "k200": {"sampling_k": 200.0},  # its own predictions replace the true frames by update ~1,500 of 4,500
    "k200-9000": {"sampling_k": 200.0, "iterations": 9000},  # the same, twice the updates
    "cdna4": {"cdna_kernels": 4},  # the release's composite: 4 CDNA-kernel copies of the previous frame join
    "actions-every-layer": {"actions_at": "every_layer"},  # the action enters every layer, not the 8 x 8 one alone
    "width12": {"width": 12},  # 1.5 times the channels of every layer
}


def warm_start(ds, base, cfg, seed: int) -> str | None:
    """Start ``cfg``'s run from the longest finished run, of the iteration counts the
    candidates over ``base`` (the preset's config) train for, that differs from it
    only in fewer ``iterations`` (``train.continue_from``); returns that run's folder."""
    from mbold.learning import train
    from mbold.planning import video

    target = video.run_dir(ds, cfg, seed, make=False)
    counts = {c.get("iterations", base.iterations) for c in CANDIDATES.values()}
    for n in sorted((n for n in counts if n < cfg.iterations), reverse=True):
        shorter = video.run_dir(ds, dataclasses.replace(cfg, iterations=n), seed, make=False)
        if train.continue_from(shorter, target):
            return str(shorter)
    return None


def trained(task: str, overrides: dict, preset: str, results_dir: str, seed: int):
    """The candidate's video model (trained, or from the cache), the notebook session
    it was made in, and the finished run it continued (or None)."""
    from mbold.core import context
    from mbold.planning import video
    from mbold.study.session import Session

    nb = Session("a2_mpc", task, seed, preset, results_dir)
    ds = nb.dataset
    base = nb.config("video_model")
    cfg = dataclasses.replace(base, **overrides)
    resumed = warm_start(ds, base, cfg, 0)
    with context.using(progress=False):
        vid, vlog = video.fit(ds, cfg, seed=0)
    return nb, cfg, vid, vlog, resumed


def measure(task: str, name: str, overrides: dict, preset: str, results_dir: str, seed: int,
            resumed: str | None = None, goals_planned: int = 20) -> dict:
    from mbold.learning import train
    from mbold.planning import video
    from mbold.distances import qfunction
    from mbold.envs import make
    from mbold.planning.cem import pixel_cost, ranking_agreement, run_on_goals

    nb, cfg, vid, vlog, _ = trained(task, overrides, preset, results_dir, seed)
    ds, goals, ev = nb.dataset, nb.goals, nb.evaluation
    a1 = nb.read("a1_distance")
    qdist, _ = qfunction.fit(task, ds, qfunction.QConfig(**a1["config"]), seed=seed)
    t0 = time.perf_counter()
    pred = video.evaluate_prediction(vid, ds, "val", n=ev.video_eval_windows, seed=seed)
    planner = nb.config("planner")
    ranking = ranking_agreement(task, vid.imagine, {"learned distance": qdist.cost, "pixel cost": pixel_cost}, ds,
                                planner, starts=ev.ranking_starts, seed=seed)
    env = make(task)
    plans = {name: run_on_goals(task, vid.imagine, cost, goals, planner, seed=seed, name=name, env=env,
                                limit=goals_planned)
             for name, cost in (("mbold", qdist.cost), ("visual_foresight", pixel_cost))}
    env.close()
    mbold_run, vf = plans["mbold"], plans["visual_foresight"]
    val = vlog[vlog["val/l1"].notna()] if "val/l1" in vlog else vlog.iloc[:0]
    return {"task": task, "candidate": name, "overrides": overrides, "config": dataclasses.asdict(cfg),
            "resumed_from": resumed, "parameters": sum(p.numel() for p in vid.model.parameters()),
            "train_seconds": float(vlog["seconds"].iloc[-1]), "seconds": time.perf_counter() - t0,
            "validation_curve": {"update": val["update"].astype(int).tolist(), "l1": val["val/l1"].tolist(),
                                 "psnr_last": val["val/psnr_last"].tolist()},
            "training_curve": train.curve(vlog, "video/l1"),
            **{k: [float(v) for v in pred[k]] for k in ("psnr", "ssim", "psnr_copy", "ssim_copy")},
            "ranking": ranking, "success_rate": mbold_run["success_rate"], "n_goals": mbold_run["n_goals"],
            "seconds_per_plan": mbold_run["seconds_per_plan"],
            "per_goal": [bool(r["success"]) for r in mbold_run["per_goal"]],
            "visual_foresight": {"success_rate": vf["success_rate"], "seconds_per_plan": vf["seconds_per_plan"],
                                 "per_goal": [bool(r["success"]) for r in vf["per_goal"]]}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", required=True, help="the preset's results folder (like results/cpu), holding its a1_distance records")
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--tasks", nargs="+", default=["push", "door"])
    ap.add_argument("--candidates", nargs="+", choices=list(CANDIDATES), default=list(CANDIDATES))
    ap.add_argument("--seed", type=int, default=0, help="the Q-distance's and the planner's seed")
    ap.add_argument("--goals", type=int, default=20, help="the test goals each candidate plans on (the first ones)")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1]
                                         / "results/benchmarks/video_candidates.json"))
    args = ap.parse_args()
    from filelock import FileLock

    from mbold.report import bench
    from mbold.core import cache
    from mbold.analysis import compare

    out, first = Path(args.out), next(iter(CANDIDATES))
    for task in args.tasks:
        resumed = {}  # every model first, shorter ones before the longer ones that continue them
        for name in sorted(args.candidates, key=lambda n: CANDIDATES[n].get("iterations", 0)):
            resumed[name] = trained(task, CANDIDATES[name], args.preset, args.results, args.seed)[-1]
        for name in args.candidates:
            row = {**measure(task, name, CANDIDATES[name], args.preset, args.results, args.seed, resumed[name],
                             args.goals),
                   "preset": args.preset}
            row["mbold_against_visual_foresight"] = compare.paired(
                [{"success": s} for s in row["per_goal"]], [{"success": s} for s in row["visual_foresight"]["per_goal"]])
            with FileLock(str(out) + ".lock"):  # one process per task may write here at once
                doc = json.loads(out.read_text()) if out.exists() else {}
                rows = {(r["task"], r["candidate"]): r for r in doc.get("rows", [])}
                rows[(task, name)] = row
                base = rows.get((task, first))
                for (t, n), r in rows.items():  # each against the first candidate, where that one is measured
                    if t == task and n != first and base is not None:
                        r["against_first"] = compare.paired([{"success": s} for s in r["per_goal"]],
                                                            [{"success": s} for s in base["per_goal"]])
                cache.atomic_write_text(out, json.dumps({"machine": bench.machine(), "rows": list(rows.values())},
                                                        indent=1, default=float))
            r = row["ranking"]["learned distance"]
            print(f"{task} {name}: MBOLD {compare.rate([{'success': s} for s in row['per_goal']])} of "
                  f"{row['n_goals']}, Visual Foresight {row['visual_foresight']['success_rate']:.2f}; ranking "
                  f"Spearman {r['mean_spearman']:.2f}, best among the simulator's elites {r['best_in_top_rate']:.0%}; "
                  f"PSNR at +13 {row['psnr'][-1]:.1f} dB; train {row['train_seconds']:.0f} s, "
                  f"{row['seconds_per_plan']:.2f} s per plan", flush=True)

if __name__ == "__main__":
    main()
