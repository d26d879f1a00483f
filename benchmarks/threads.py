"""OpenMP's wait policy on a busy machine: one Q-distance update (A.1's TD3 + CQL,
batch 32 + 32, the cpu preset's networks) timed with torch computing on every
core while as many other processes keep those cores busy, and without them:

- baseline: OpenMP's default wait policy (torch imported before ``mbold``), in
  which idle threads spin and hold cores that other processes need;
- ours: the policy ``mbold`` sets on import (``OMP_WAIT_POLICY=PASSIVE``);
- for reference, one thread (what each of the runner's parallel jobs uses).

Each case runs in its own process, since OpenMP reads the policy when it loads.

    python benchmarks/threads.py   ->   results/benchmarks/threads.json
"""
import json
import multiprocessing as mp
import os
import subprocess
import sys
import time

import cli  # benchmarks/cli.py, beside this script

CASES = ("default", "passive", "one_thread")


def spin(stop) -> None:
    while not stop.is_set():
        pass


def worker(case: str, updates: int) -> float:
    """Seconds per update in this process, configured as ``case`` says."""
    if case == "default":
        import torch  # noqa: F401  (before mbold: OpenMP keeps its default policy)
    import mbold  # noqa: F401
    import numpy as np
    import torch

    if case == "one_thread":
        torch.set_num_threads(1)
    from mbold.distances.qfunction import QDistance

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    q = QDistance("push")
    image = lambda: rng.integers(0, 256, (64, 64, 64, 3), dtype=np.uint8)  # noqa: E731
    b = {"obs": image(), "next_obs": image(), "goal": image(),
         "action": rng.uniform(-1, 1, (64, 4)).astype(np.float32), "reached": rng.random(64) < 0.3,
         "negative": np.arange(64) >= 32}
    for _ in range(2):
        q.update(b)
    t = time.perf_counter()
    for _ in range(updates):
        q.update(b)
    return (time.perf_counter() - t) / updates


def timed(case: str, updates: int) -> float:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, __file__, "--worker", case, "--updates", str(updates)], env=env,
                         check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    args = cli.arguments(__doc__, "threads", CASES, worker, "--updates", int, 8)
    if args is None:
        return
    from mbold.report import bench

    seconds = {"idle": {c: timed(c, args.updates) for c in CASES}}
    stop = mp.Event()
    load = [mp.Process(target=spin, args=(stop,), daemon=True) for _ in range(os.cpu_count() or 1)]
    for p in load:
        p.start()
    try:
        seconds["loaded"] = {c: timed(c, args.updates) for c in CASES}
    finally:
        stop.set()
        for p in load:
            p.join()
    for state, s in seconds.items():
        print(f"{state}: " + ", ".join(f"{c} {1000 * v:.0f} ms" for c, v in s.items()))
    rec = bench.write(args.out, seconds["loaded"]["passive"], seconds["loaded"]["default"], "s per update",
                      cases=seconds, busy_processes=len(load), threads=os.cpu_count(),
                      note="ours: passive wait policy with every core's thread on a loaded machine; "
                           "baseline: OpenMP's default policy, same load")
    print(json.dumps({k: rec[k] for k in ("ours", "baseline", "ratio")}))


if __name__ == "__main__":
    main()
