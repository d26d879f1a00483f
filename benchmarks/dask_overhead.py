"""The CPU the runner's Dask cluster takes from the runs it executes: a local
cluster of two one-thread workers (``mbold.study.scheduler.client``, as ``--jobs 2``
makes it), each worker busy with a task that sleeps, and the CPU seconds of the
scheduler, nanny and worker processes over that time, as a share of one core:

- baseline: Dask's own settings for the worker profiler (samples each worker's
  threads every 10 ms) and the event loops' tick (every 20 ms);
- ours: the runner's (``mbold.study.scheduler.CONFIG``: profiler off, tick every 1 s).

On the 2-core machine every share of a core the cluster takes is taken from the
two runs. Each case runs in its own process (Dask reads its settings once).

    python benchmarks/dask_overhead.py   ->   results/benchmarks/dask_overhead.json
"""
import json
import subprocess
import sys
import time

import cli  # benchmarks/cli.py, beside this script

CASES = ("dask_defaults", "runner")
QUIET = ("distributed.worker.profile.enabled", "distributed.admin.tick.interval")


def worker(case: str, seconds: float) -> float:
    """Percent of one core the cluster's processes used while its workers slept."""
    import psutil

    from mbold.study import scheduler

    if case == "dask_defaults":
        scheduler.CONFIG = {k: v for k, v in scheduler.CONFIG.items() if k not in QUIET}
    with scheduler.client(jobs=2) as c:
        futures = [c.submit(time.sleep, seconds + 10, pure=False) for _ in range(2)]
        time.sleep(5)  # the workers started and took their task
        procs = [psutil.Process(), *psutil.Process().children(recursive=True)]
        before = [sum(p.cpu_times()[:2]) for p in procs]
        time.sleep(seconds)
        used = sum(sum(p.cpu_times()[:2]) - b for p, b in zip(procs, before))
        c.cancel(futures)
    return 100.0 * used / seconds


def main() -> None:
    args = cli.arguments(__doc__, "dask_overhead", CASES, worker, "--seconds", float, 30.0)
    if args is None:
        return
    from mbold.report import bench

    share = {}
    for case in CASES:
        out = subprocess.run([sys.executable, __file__, "--worker", case, "--seconds", str(args.seconds)],
                             check=True, capture_output=True, text=True)
        share[case] = float(out.stdout.strip().splitlines()[-1])
        print(f"{case}: {share[case]:.1f} % of a core", flush=True)
    rec = bench.write(args.out, share["runner"], share["dask_defaults"], "percent of one core",
                      cases=share, seconds=args.seconds, workers=2,
                      note="the scheduler, nanny and worker processes of a 2-worker local cluster whose workers "
                           "sleep; ours: mbold.study.scheduler.CONFIG, baseline: Dask's profiler and tick settings")
    print(json.dumps({k: rec[k] for k in ("ours", "baseline", "ratio")}))


if __name__ == "__main__":
    main()
