"""Throughput of the runner's parallel jobs (``python -m mbold run --jobs N``): the
study's three costliest kinds of work timed in one process computing with every
core, against ``jobs`` processes at once computing with ``cores // jobs`` threads
each, in the same run:

- ``q_distance``: A.1's TD3 + CQL update (batch 32 future + 32 negative goals);
- ``video``: one update of the cpu preset's video model (width 8, no CDNA, batch 16);
- ``plan``: one CEM replanning step of Table 3 with that model (600 imagined
  sequences of 13 frames, scored by a Q-distance).

Ours is the parallel jobs' combined time per unit of work (each job's time per
unit divided by the number of jobs), the baseline the single process's.

    python benchmarks/jobs.py   ->   results/benchmarks/jobs.json
"""
import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

WORK = ("q_distance", "video", "plan")


def worker(kind: str, data: Path, threads: int) -> float:
    """Seconds per unit of ``kind`` with ``threads`` threads."""
    import mbold  # noqa: F401  (before torch: its thread settings)
    import numpy as np
    import torch

    torch.set_num_threads(threads)
    from mbold.planning import video
    from mbold.data.dataset import Dataset
    from mbold.distances import qfunction
    from mbold.data.goals import GoalSampler
    from mbold.planning.cem import CEMConfig, CEMPlanner

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    ds = Dataset(data)
    if kind == "plan":
        vid = video.VideoLearner(video.VideoConfig(width=8, cdna_kernels=0))
        p = CEMPlanner("door", vid.imagine, qfunction.QDistance("door").eval().cost, CEMConfig())
        episode = ds.images[ds.split("val")[0]]
        p.reset(None, {"goal_image": np.asarray(episode[-1])})
        p.frames = list(np.asarray(episode[:2]))
        units = [None] * 4
        step = lambda _: p.plan()  # noqa: E731
    elif kind == "video":
        learner = video.VideoLearner(video.VideoConfig(width=8, cdna_kernels=0))
        units = [video.windows(ds, "train", rng, learner.cfg.batch_size) for _ in range(14)]
        step = learner.update
    else:
        cfg = qfunction.QConfig()
        sampler = GoalSampler(ds, "train", p=cfg.p, future=cfg.future_goals, negatives=cfg.negatives("door"),
                              knn_frames=cfg.knn_frames, seed=0)
        learner = qfunction.QDistance("door", cfg)
        units = [sampler.batch(rng, cfg.batch_size) for _ in range(43)]
        step = learner.update
    step(units[0])  # warm up
    t = time.perf_counter()
    for u in units[1:]:
        step(u)
    return (time.perf_counter() - t) / (len(units) - 1)


def launch(kind: str, data: Path, threads: int, n: int) -> list[float]:
    """``n`` workers at once, each timing ``kind`` with ``threads`` threads."""
    from mbold.report import bench

    cmd = [sys.executable, __file__, "--worker", kind, "--data", str(data), "--threads", str(threads)]
    return bench.launch(cmd, n, f"{kind} worker")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="results/benchmarks/jobs.json")
    ap.add_argument("--worker", choices=WORK, help=argparse.SUPPRESS)
    ap.add_argument("--data", help=argparse.SUPPRESS)
    ap.add_argument("--threads", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker, Path(args.data), args.threads)))
        return
    from mbold.report import bench
    from mbold.data.dataset import CollectConfig, collect

    cores = os.cpu_count() or 1
    if not 1 < args.jobs <= cores:
        raise SystemExit(f"--jobs must be between 2 and the {cores} cores, got {args.jobs}")
    single, parallel = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "door"
        collect(CollectConfig(task="door", episodes=60, seed=0), data)
        for kind in WORK:
            single[kind] = launch(kind, data, cores, 1)[0]
            each = launch(kind, data, cores // args.jobs, args.jobs)
            parallel[kind] = sum(each) / len(each) / args.jobs
    ratios = {k: single[k] / parallel[k] for k in WORK}
    rec = bench.write(Path(args.out), ours=sum(parallel.values()), baseline=sum(single.values()),
                      unit=f"seconds per unit of each kind of work, summed; {args.jobs} jobs of "
                           f"{cores // args.jobs} threads against 1 of {cores}",
                      seconds_single=single, seconds_parallel=parallel, ratio_by_kind=ratios, jobs=args.jobs)
    print(f"{args.jobs} jobs x {cores // args.jobs} threads against 1 x {cores}: "
          + ", ".join(f"{k} x{r:.2f}" for k, r in ratios.items()) + f"; all x{rec['ratio']:.2f}")


if __name__ == "__main__":
    main()
