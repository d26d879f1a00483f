"""Helpers shared by the scripts in ``benchmarks/``: timing and the JSON they write."""
from __future__ import annotations

import os
import platform
import time

from mbold import cache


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


def launch(cmd: list[str], n: int = 1, what: str = "worker") -> list:
    """Run ``n`` copies of ``cmd`` at once (a benchmark's worker processes); each
    prints its result as JSON on its last line."""
    import json
    import subprocess

    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(n)]
    out = [p.communicate()[0] for p in procs]
    if any(p.returncode for p in procs):
        raise RuntimeError(f"a {what} failed: {out}")
    return [json.loads(o.strip().splitlines()[-1]) for o in out]


def write(path, ours: float, baseline: float, unit: str, higher_is_better: bool = False,
          **extra) -> dict:
    """``ratio`` says how many times better ours is: baseline / ours for costs,
    ours / baseline for rates (``higher_is_better``)."""
    ratio = ours / baseline if higher_is_better else baseline / ours
    record = {"ours": ours, "baseline": baseline, "unit": unit, "ratio": ratio,
              "higher_is_better": higher_is_better, "machine": machine(), **extra}
    cache.atomic_write_json(path, record)
    return record
