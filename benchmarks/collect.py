"""Throughput of random-policy data collection (frames per second, rendering
included), with one worker process per core against a single process, in one run.

    python benchmarks/collect.py   ->   results/benchmarks/collect.json
"""
import argparse
import os
import tempfile
import time
from pathlib import Path

from mbold.report import bench
from mbold.data.dataset import EPISODE_STEPS, CollectConfig, collect
from mbold.envs import TASKS


def fps(task: str, episodes: int, workers: int) -> float:
    cfg = CollectConfig(task=task, episodes=episodes, seed=99, shard_size=max(1, episodes // 8))
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        collect(cfg, Path(tmp) / "ds", workers=workers)
        return episodes * (EPISODE_STEPS + 1) / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=160, help="episodes per task and setting")
    ap.add_argument("--out", default="results/benchmarks/collect.json")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    per_task = {}
    for task in TASKS:
        per_task[task] = {"one_process_fps": fps(task, args.episodes, 1),
                          f"{cores}_workers_fps": fps(task, args.episodes, cores)}
        print(task, {k: round(v) for k, v in per_task[task].items()})
    ours = sum(v[f"{cores}_workers_fps"] for v in per_task.values()) / len(TASKS)
    base = sum(v["one_process_fps"] for v in per_task.values()) / len(TASKS)
    rec = bench.write(Path(args.out), ours=ours, baseline=base, higher_is_better=True,
                      unit=f"frames per second (64x64, rendering included), {cores} workers vs one process",
                      episodes=args.episodes, per_task=per_task)
    print(f"{rec['ours']:.0f} frames/s with {cores} workers, {rec['baseline']:.0f} with one process "
          f"(x{rec['ratio']:.2f})")


if __name__ == "__main__":
    main()
