"""Success rates with their 95% intervals, comparisons on the same goals and seeds,
and the verdict rule the tables apply to the paper's statements.

What a verdict is about: the task's goals, of which the 100 fixed test goals are a
sample, and the learners' and planners' seeds. The seeds of a task plan on the same
goals, share its dataset and video model, and a goal hard for a method is hard for it
in every seed: the goals, not the goal-seed pairs, are the independent draws. So every
interval resamples goals as clusters, the same goal indices for every seed and for
both methods of a comparison; each goal counts with its mean over the seeds that ran
it (the seeds are nested in the goals, so a goal's mean carries their spread within
it: no second stage over seeds is added).

- A rate: of one seed, Wilson's interval (``scipy.stats.binomtest``); of several, the
  percentile bootstrap over goals of the mean of the per-goal means
  (``scipy.stats.bootstrap``), or Wilson's on the goals where every per-goal mean is
  the same (a bootstrap of constant data has no width).
- A comparison of two methods: per goal, the mean over seeds of the difference of
  their outcomes; the mean of those over goals, its percentile bootstrap interval
  over goals, and the sign-flip permutation test of the per-goal differences
  (``scipy.stats.permutation_test``, two-sided: under "no difference", each goal's
  difference is as likely to have either sign). That test, rather than Wilcoxon's
  signed rank (which drops the goals with no difference and ranks the rest, where
  the differences take a few values) or McNemar's (for one outcome per goal), has
  the bootstrap's unit and statistic. Its p is exact (four goals only one method
  reaches, all one way: p = 0.125): a per-goal difference is a mean over a few
  seeds, a multiple of 1/60 for up to six seeds, so the distribution of the signed
  sum over every one of the 2^n flips is counted on that grid (``sign_flip_p``);
  differences off the grid are counted over every flip of up to 16 goals, else
  from ``EXACT_FALLBACK`` random ones. Where every
  difference is the same (all ties, say), the bootstrap has no width; the interval
  is then the conservative one from the Wilson intervals of the two shares of goals
  that one method did better on: from a's lower bound minus b's upper bound to a's
  upper bound minus b's lower bound.
- The verdict on a statement "a beats b": *does not hold* where the interval lies
  below zero, or below the paper's own effect where the paper gives one; *holds*
  where it lies above zero otherwise; either only where the sign-flip test agrees
  (p < 0.05): a percentile bootstrap is too narrow when few goals differ; *inconclusive*
  else, with the interval's width and about how many goals would make it exclude
  zero at today's difference (the width shrinks as one over the square root of the
  goals). A statement "a and b are the same" holds where the interval lies within
  ``EQUIVALENCE_MARGIN`` of zero and does not hold where it excludes zero.

``tests/test_stats.py`` calibrates the rule on simulated goal-driven outcomes: how
often it decides a difference that is not there, at one and three seeds, and how
often the interval covers a known difference.
"""
from __future__ import annotations

import math

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 10_000
EQUIVALENCE_MARGIN = 0.1  # two success rates closer than this count as the same
TEST = "sign-flip permutation test of the per-goal differences"
GRID = 60  # the per-goal differences are multiples of 1/GRID (a mean over 1 to 6 seeds)
EXACT_FALLBACK = 200_000  # random flips where a difference is off the grid


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def _bootstrap(per_goal: np.ndarray) -> tuple[float, float]:
    """The percentile interval of the mean of ``per_goal`` (one value per goal), goals resampled."""
    from scipy.stats import bootstrap

    res = bootstrap((per_goal,), _mean, vectorized=True, n_resamples=RESAMPLES, confidence_level=CONFIDENCE,
                    method="percentile", rng=np.random.default_rng(0))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def per_goal(outcomes: list) -> np.ndarray:
    """``outcomes``: per seed, one value per goal, the seeds' goals the same goals in
    the same order (a seed may have run fewer: the first ones). Each goal's mean
    over the seeds that ran it."""
    seeds = [np.asarray(o, dtype=float) for o in outcomes if len(o)]
    if not seeds:
        raise ValueError("stats: no outcomes")
    n = max(len(s) for s in seeds)
    total, count = np.zeros(n), np.zeros(n)
    for s in seeds:
        total[:len(s)] += s
        count[:len(s)] += 1
    return total / count


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95% Wilson interval of ``successes`` in ``n``."""
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(CONFIDENCE, method="wilson")
    return float(ci.low), float(ci.high)


def rate(outcomes: list) -> dict:
    """``outcomes``: per seed, the success (0/1) of each goal. The success rate (the
    mean over goals of each goal's mean over its seeds), its 95% interval and how it
    was computed."""
    seeds = [o for o in outcomes if len(o)]
    m = per_goal(seeds)
    r, goals = float(m.mean()), len(m)
    if len(seeds) == 1 or np.all(m == m[0]):
        (lo, hi), how = wilson(round(r * goals), goals), "Wilson" + (" over goals" if len(seeds) > 1 else "")
    else:
        (lo, hi), how = _bootstrap(m), "bootstrap over goals (each goal's mean over the seeds)"
    return {"rate": r, "low": lo, "high": hi, "seeds": len(seeds), "goals": min(len(s) for s in seeds),
            "method": how}


def sign_flip_p(d: np.ndarray) -> float:
    """The two-sided p of the sign-flip permutation test that the per-goal differences
    ``d`` are centred on zero: the share of the 2^n sign flips whose sum is at least as
    far from zero as the observed one, counted exactly on the grid of multiples of
    1/``GRID`` (the distribution of the signed sum, one goal at a time), else over
    every flip of up to 16 goals, else from ``EXACT_FALLBACK`` random flips."""
    d = np.asarray(d, dtype=float)
    d = d[d != 0]  # a goal with no difference flips to itself
    if len(d) < 2:  # none, or one: either sign gives the same |mean|
        return 1.0
    steps = np.rint(np.abs(d) * GRID).astype(np.int64)
    if np.allclose(steps / GRID, np.abs(d), rtol=0, atol=1e-9):
        chance = np.zeros(2 * int(steps.sum()) + 1)
        chance[0] = 1.0  # of the signed sum so far, offset by the steps seen (index = sum + seen)
        seen = 0
        for s in steps:  # each goal adds +s or -s with chance 1/2
            grown = np.zeros_like(chance)
            grown[:2 * seen + 1] += 0.5 * chance[:2 * seen + 1]
            grown[2 * s:2 * s + 2 * seen + 1] += 0.5 * chance[:2 * seen + 1]
            chance, seen = grown, seen + int(s)
        observed = abs(int(np.rint(d * GRID).sum()))
        sums = np.abs(np.arange(len(chance)) - seen)
        return float(min(1.0, chance[sums >= observed].sum()))
    if len(d) <= 16:  # every flip
        flips = 1.0 - 2.0 * ((np.arange(2 ** len(d))[:, None] >> np.arange(len(d))) & 1)
        return float(np.mean(np.abs(flips @ d) >= abs(d.sum()) - 1e-12))
    flips = np.random.default_rng(0).choice([-1.0, 1.0], size=(EXACT_FALLBACK, len(d)))
    far = np.abs(flips @ d) >= abs(d.sum()) - 1e-12
    return float((far.sum() + 1) / (EXACT_FALLBACK + 1))


def p_text(p: float) -> str:
    """A p as the tables print it: two significant figures, "p < 0.0001" below that."""
    return "p < 0.0001" if p < 1e-4 else f"p = {p:.2g}"


def paired(a: list, b: list) -> dict:
    """``a``, ``b``: per seed, the outcomes of two methods on the same goals (in the
    same order). The mean over goals of the per-goal difference a - b (each goal's
    mean over seeds), its 95% interval over goals and the sign-flip test's p."""
    if len(a) != len(b) or any(len(x) != len(y) for x, y in zip(a, b)):
        raise ValueError("stats.paired: the two methods' outcomes are not on the same seeds and goals")
    diffs = [np.asarray(x, dtype=float) - np.asarray(y, dtype=float) for x, y in zip(a, b) if len(x)]
    if not diffs:
        raise ValueError("stats.paired: no goal that both methods ran")
    d = per_goal(diffs)
    goals = len(d)
    if np.all(d == d[0]):
        only_a, only_b = int((d > 0).sum()), int((d < 0).sum())
        (a_lo, a_hi), (b_lo, b_hi) = wilson(only_a, goals), wilson(only_b, goals)
        lo, hi = a_lo - b_hi, a_hi - b_lo
    else:
        lo, hi = _bootstrap(d)
    return {"difference": float(d.mean()), "low": lo, "high": hi, "seeds": len(diffs),
            "goals": min(len(x) for x in diffs), "p": sign_flip_p(d), "test": TEST}


def share(gain: list, loss: list) -> dict:
    """``gain``, ``loss``: per seed, per-goal differences on the same goals (a - b and c - b,
    say). The ratio of their means (what share of ``loss`` ``gain`` makes up) and its 95%
    percentile interval, goals resampled as clusters (each goal's mean over seeds, both
    resampled together); a resample whose loss is zero has no ratio and is left out, and
    ``undefined`` says how many were. None for the ratio where the mean loss is zero."""
    g, l = per_goal(gain), per_goal(loss)
    if len(g) != len(l):
        raise ValueError("stats.share: the gain and the loss are not on the same goals")
    if l.mean() == 0:
        return {"share": None, "low": None, "high": None, "goals": len(g), "undefined": RESAMPLES}
    picks = np.random.default_rng(0).integers(0, len(g), size=(RESAMPLES, len(g)))
    num, den = g[picks].mean(axis=1), l[picks].mean(axis=1)
    ratios = num[den != 0] / den[den != 0]
    tail = 100 * (1 - CONFIDENCE) / 2
    low, high = np.percentile(ratios, [tail, 100 - tail])
    return {"share": float(g.mean() / l.mean()), "low": float(low), "high": float(high), "goals": len(g),
            "undefined": int((den == 0).sum())}


def verdict(diff: dict, paper_effect: float | None = None, same: bool = False) -> dict:
    """The verdict on "a beats b" (or, with ``same``, "a and b are the same") from a
    ``paired`` difference; ``paper_effect`` is the paper's own a - b where it gives one."""
    lo, hi, d, goals = diff["low"], diff["high"], diff["difference"], diff["goals"]
    width = hi - lo
    p = diff.get("p")
    decisive = p is None or p < 1 - CONFIDENCE  # the sign-flip test agrees that the two differ
    undecided = None if decisive else {
        "verdict": "inconclusive",
        "why": f"the interval [{lo:+.2f}, {hi:+.2f}] excludes 0, but the sign-flip test gives {p_text(p)}: too few "
               "goals on which the two differ"}
    if same:
        if lo > 0 or hi < 0:
            return {"verdict": "does not hold", "why": f"the interval [{lo:+.2f}, {hi:+.2f}] excludes 0"} if decisive \
                else undecided
        if -EQUIVALENCE_MARGIN <= lo and hi <= EQUIVALENCE_MARGIN:
            return {"verdict": "holds", "why": f"the interval lies within ±{EQUIVALENCE_MARGIN}"}
        return {"verdict": "inconclusive", "why": f"the interval is {width:.2f} wide; within ±{EQUIVALENCE_MARGIN} "
                                                  f"needs about {_goals_for(width, 2 * EQUIVALENCE_MARGIN, goals)} goals"}
    if hi < 0 and decisive:
        return {"verdict": "does not hold", "why": f"the interval [{lo:+.2f}, {hi:+.2f}] lies below 0"}
    if paper_effect is not None and hi < paper_effect:
        return {"verdict": "does not hold", "why": f"the interval [{lo:+.2f}, {hi:+.2f}] lies below the paper's "
                                                   f"{paper_effect:+.2f}"}
    if lo > 0 or hi < 0:
        return {"verdict": "holds", "why": f"the interval [{lo:+.2f}, {hi:+.2f}] lies above 0"} if lo > 0 and decisive \
            else undecided
    if d > 0:
        more = f"about {_goals_for(width, 2 * abs(d), goals)} goals would exclude 0 at this difference"
    else:
        more = "no difference in the paper's direction at these goals"
    return {"verdict": "inconclusive", "why": f"the interval is {width:.2f} wide; {more}"}


def _goals_for(width: float, target: float, goals: int) -> int:
    """Goals for an interval of ``width`` at ``goals`` to shrink to ``target``."""
    return max(goals + 1, int(math.ceil(goals * (width / target) ** 2))) if target > 0 else goals
