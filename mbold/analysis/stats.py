"""Success rates with their 95% intervals, comparisons on the same goals and seeds,
and the verdict rule the tables apply to the paper's statements.

- A rate: of one seed, Wilson's interval (``scipy.stats.binomtest``); of several,
  the percentile bootstrap over goals stratified by seed (``scipy.stats.bootstrap``
  resamples the goals of each seed on their own), or Wilson's on the pooled
  outcomes where every outcome is the same (a bootstrap of constant data has no
  width).
- A comparison of two methods: per seed, the per-goal difference of their outcomes
  on the goals both ran; its mean with the same stratified bootstrap interval, and
  McNemar's exact test (the binomial test of the goals only one of the two reached,
  pooled over the seeds). Where every difference is the same (all ties, say), the bootstrap
  has no width; the interval is then the conservative one from the Wilson intervals
  of the two shares of goals that only one method reached: from a's lower bound
  minus b's upper bound to a's upper bound minus b's lower bound.
- The verdict on a statement "a beats b": *does not hold* where the interval lies
  below zero, or below the paper's own effect where the paper gives one; *holds*
  where it lies above zero otherwise; either only where McNemar's test agrees
  (p < 0.05): a percentile bootstrap is too narrow when few goals are reached by one
  method alone (4 of 20, all one way, give an interval above zero at p = 0.125);
  *inconclusive* else, with the interval's width
  and about how many goals per seed would make it exclude zero at today's
  difference (the width shrinks as one over the square root of the goals). A
  statement "a and b are the same" holds where the interval lies within
  ``EQUIVALENCE_MARGIN`` of zero and does not hold where it excludes zero.
"""
from __future__ import annotations

import math

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 10_000
EQUIVALENCE_MARGIN = 0.1  # two success rates closer than this count as the same


def _bootstrap(samples: list[np.ndarray]) -> tuple[float, float]:
    from scipy.stats import bootstrap

    res = bootstrap(tuple(samples), lambda *s, axis: np.concatenate(s, axis=axis).mean(axis=axis), vectorized=True,
                    n_resamples=RESAMPLES, confidence_level=CONFIDENCE, method="percentile",
                    rng=np.random.default_rng(0))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95% Wilson interval of ``successes`` in ``n``."""
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(CONFIDENCE, method="wilson")
    return float(ci.low), float(ci.high)


def rate(outcomes: list) -> dict:
    """``outcomes``: per seed, the success (0/1) of each goal. The success rate over
    all of them, its 95% interval and how it was computed."""
    seeds = [np.asarray(o, dtype=float) for o in outcomes if len(o)]
    if not seeds:
        raise ValueError("stats.rate: no outcomes")
    pooled = np.concatenate(seeds)
    k, n = int(pooled.sum()), len(pooled)
    if len(seeds) == 1 or np.all(pooled == pooled[0]):
        (lo, hi), how = wilson(k, n), "Wilson"
    else:
        (lo, hi), how = _bootstrap(seeds), "bootstrap over goals, stratified by seed"
    return {"rate": k / n, "low": lo, "high": hi, "seeds": len(seeds), "goals": min(len(s) for s in seeds),
            "method": how}


def paired(a: list, b: list) -> dict:
    """``a``, ``b``: per seed, the outcomes of two methods on the same goals (in the
    same order). The mean difference a - b, its 95% interval and McNemar's exact
    p-value of the goals only one of them reached, pooled over seeds."""
    if len(a) != len(b) or any(len(x) != len(y) for x, y in zip(a, b)):
        raise ValueError("stats.paired: the two methods' outcomes are not on the same seeds and goals")
    diffs = [np.asarray(x, dtype=float) - np.asarray(y, dtype=float) for x, y in zip(a, b) if len(x)]
    if not diffs:
        raise ValueError("stats.paired: no goal that both methods ran")
    pooled = np.concatenate(diffs)
    d = float(pooled.mean())
    if np.all(pooled == pooled[0]):
        n, only_a, only_b = len(pooled), int((pooled > 0).sum()), int((pooled < 0).sum())
        (a_lo, a_hi), (b_lo, b_hi) = wilson(only_a, n), wilson(only_b, n)
        lo, hi = a_lo - b_hi, a_hi - b_lo
    else:
        lo, hi = _bootstrap(diffs)
    from scipy.stats import binomtest

    only_a, only_b = int((pooled > 0).sum()), int((pooled < 0).sum())
    return {"difference": d, "low": lo, "high": hi, "seeds": len(diffs), "goals": min(len(x) for x in diffs),
            "mcnemar_p": float(binomtest(only_a, only_a + only_b).pvalue) if only_a + only_b else 1.0}


def verdict(diff: dict, paper_effect: float | None = None, same: bool = False) -> dict:
    """The verdict on "a beats b" (or, with ``same``, "a and b are the same") from a
    ``paired`` difference; ``paper_effect`` is the paper's own a - b where it gives one."""
    lo, hi, d, goals = diff["low"], diff["high"], diff["difference"], diff["goals"]
    width = hi - lo
    p = diff.get("mcnemar_p")
    decisive = p is None or p < 1 - CONFIDENCE  # McNemar's exact test agrees that the two differ
    undecided = None if decisive else {
        "verdict": "inconclusive",
        "why": f"the interval [{lo:+.2f}, {hi:+.2f}] excludes 0, but McNemar's exact test gives p = {p:.2g}: too few "
               "goals reached by one alone"}
    if same:
        if lo > 0 or hi < 0:
            return {"verdict": "does not hold", "why": f"the interval [{lo:+.2f}, {hi:+.2f}] excludes 0"} if decisive \
                else undecided
        if -EQUIVALENCE_MARGIN <= lo and hi <= EQUIVALENCE_MARGIN:
            return {"verdict": "holds", "why": f"the interval lies within ±{EQUIVALENCE_MARGIN}"}
        return {"verdict": "inconclusive", "why": f"the interval is {width:.2f} wide; within ±{EQUIVALENCE_MARGIN} "
                                                  f"needs about {_goals_for(width, 2 * EQUIVALENCE_MARGIN, goals)} goals per seed"}
    if hi < 0 and decisive:
        return {"verdict": "does not hold", "why": f"the interval [{lo:+.2f}, {hi:+.2f}] lies below 0"}
    if paper_effect is not None and hi < paper_effect:
        return {"verdict": "does not hold", "why": f"the interval [{lo:+.2f}, {hi:+.2f}] lies below the paper's "
                                                   f"{paper_effect:+.2f}"}
    if lo > 0 or hi < 0:
        return {"verdict": "holds", "why": f"the interval [{lo:+.2f}, {hi:+.2f}] lies above 0"} if lo > 0 and decisive \
            else undecided
    if d > 0:
        more = f"about {_goals_for(width, 2 * abs(d), goals)} goals per seed would exclude 0 at this difference"
    else:
        more = "no difference in the paper's direction at these goals"
    return {"verdict": "inconclusive", "why": f"the interval is {width:.2f} wide; {more}"}


def _goals_for(width: float, target: float, goals: int) -> int:
    """Goals per seed for an interval of ``width`` at ``goals`` to shrink to ``target``."""
    return max(goals + 1, int(math.ceil(goals * (width / target) ** 2))) if target > 0 else goals
