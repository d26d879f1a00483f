"""How often the verdict rule (``mbold.analysis.stats``) is wrong, on simulated outcomes
that are goal-driven as this study's are.

    python -m mbold.analysis.calibration [--trials 1000] [--goals 100] [--seeds 1 3] [--out FILE]

Each of ``goals`` goals is easy for a method with probability ``easy`` (drawn for each
method on its own); an easy goal is reached with probability ``p_easy`` in each seed, a
hard one with ``p_hard``; the seeds share the goals. Printed, for each number of
seeds: how often "a beats b" is decided (holds or does not hold) when both methods
have the same share of easy goals, and how often the paired interval covers a known
difference (a with ``easy + shift`` easy goals: a true difference of
``(p_easy - p_hard) * shift``). What it found, with its settings, the CPU and the
seconds it took, is written to ``--out`` (``results/benchmarks/calibration.json``,
whose table the website shows). ``tests/test_stats.py`` runs the same simulation, its
settings in the test.
"""
from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

from mbold.analysis import stats

OUT = Path(__file__).resolve().parents[2] / "results" / "benchmarks" / "calibration.json"


def outcomes(rng: np.random.Generator, seeds: int, goals: int, easy: float, p_easy: float,
             p_hard: float) -> list:
    """One method's simulated study: per seed, the success of each goal."""
    p = np.where(rng.random(goals) < easy, p_easy, p_hard)
    return [(rng.random(goals) < p).astype(int).tolist() for _ in range(seeds)]


def false_decisions(rng, trials: int, seeds: int, goals: int, easy: float, p_easy: float, p_hard: float) -> float:
    """The share of ``trials`` null studies in which the rule decides "a beats b"."""
    return sum(stats.verdict(stats.paired(outcomes(rng, seeds, goals, easy, p_easy, p_hard),
                                          outcomes(rng, seeds, goals, easy, p_easy, p_hard)))["verdict"]
               != "inconclusive" for _ in range(trials)) / trials


def coverage(rng, trials: int, seeds: int, goals: int, easy: float, shift: float, p_easy: float,
             p_hard: float) -> tuple[float, float]:
    """The share of ``trials`` studies whose interval covers the true difference, and
    the intervals' mean width."""
    true, covered, widths = (p_easy - p_hard) * shift, 0, []
    for _ in range(trials):
        d = stats.paired(outcomes(rng, seeds, goals, easy + shift, p_easy, p_hard),
                         outcomes(rng, seeds, goals, easy, p_easy, p_hard))
        covered += d["low"] <= true <= d["high"]
        widths.append(d["high"] - d["low"])
    return covered / trials, float(np.mean(widths))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mbold.analysis.calibration", description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--goals", type=int, default=100)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 3])
    ap.add_argument("--easy", type=float, default=0.5)
    ap.add_argument("--shift", type=float, default=0.05)
    ap.add_argument("--p-easy", type=float, default=0.95)
    ap.add_argument("--p-hard", type=float, default=0.05)
    ap.add_argument("--out", default=str(OUT), help="where the findings are written (JSON)")
    a = ap.parse_args(argv)
    rows, t0 = [], time.perf_counter()
    for seeds in a.seeds:
        rng = np.random.default_rng(seeds)
        wrong = false_decisions(rng, a.trials, seeds, a.goals, a.easy, a.p_easy, a.p_hard)
        cov, width = coverage(rng, a.trials, seeds, a.goals, a.easy, a.shift, a.p_easy, a.p_hard)
        print(f"{seeds} seed(s) x {a.goals} goals, {a.trials} studies each: a difference decided where there is "
              f"none in {wrong:.1%}; a difference of {(a.p_easy - a.p_hard) * a.shift:.3f} covered in {cov:.1%} "
              f"(mean width {width:.3f})")
        rows.append({"seeds": seeds, "false_decisions": wrong, "coverage": cov, "mean_width": width})
    from mbold.core import cache

    cache.atomic_write_json(Path(a.out), {
        "settings": {k: getattr(a, k) for k in ("trials", "goals", "easy", "shift", "p_easy", "p_hard")},
        "true_difference": (a.p_easy - a.p_hard) * a.shift, "rows": rows,
        "machine": {"cpu": _cpu()}, "seconds": time.perf_counter() - t0})
    return 0


def _cpu() -> str:
    try:
        return next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


if __name__ == "__main__":
    raise SystemExit(main())
