"""mbold.analysis.stats on hand-made outcomes whose answers are known: Wilson's interval, the
stratified bootstrap, the paired difference with McNemar's exact test, and the
verdict rule."""
import pytest

from mbold.analysis import stats


def test_one_seed_gets_wilsons_interval():
    r = stats.rate([[1] * 18 + [0] * 2])
    assert r["rate"] == 0.9 and r["method"] == "Wilson"
    assert (round(r["low"], 3), round(r["high"], 3)) == (0.699, 0.972)  # Wilson, 18 of 20
    assert stats.wilson(0, 20)[0] == 0.0 and round(stats.wilson(0, 20)[1], 3) == 0.161


def test_several_seeds_get_a_bootstrap_over_goals_within_each_seed():
    seeds = [[1, 0] * 10, [0, 1] * 10, [1, 1, 0, 0] * 5]  # 30 of 60
    r = stats.rate(seeds)
    assert r["rate"] == 0.5 and r["seeds"] == 3 and r["goals"] == 20 and r["method"].startswith("bootstrap")
    # the normal approximation's half-width is 1.96 * sqrt(0.25 / 60) = 0.127
    assert r["low"] < 0.5 < r["high"] and r["high"] - r["low"] == pytest.approx(0.25, abs=0.03)
    assert stats.rate(seeds) == r  # a fixed generator: the same interval every time
    every = stats.rate([[1] * 20] * 3)  # constant outcomes: a bootstrap would have no width
    assert every["method"] == "Wilson" and every["high"] == 1.0 and every["low"] == pytest.approx(0.94, abs=0.01)


def test_a_paired_difference_and_mcnemars_exact_test():
    d = stats.paired([[1] * 20], [[0] * 20])
    assert d["difference"] == 1.0 and d["high"] == 1.0 and d["low"] == pytest.approx(0.839 - 0.161, abs=1e-3)
    assert d["mcnemar_p"] == pytest.approx(2 * 0.5 ** 20)
    assert stats.verdict(d)["verdict"] == "holds"
    ties = stats.paired([[0] * 4], [[0] * 4])  # four ties say little: no zero-width interval
    assert ties["difference"] == 0.0 and ties["low"] == pytest.approx(-0.49, abs=0.01) == -ties["high"]
    assert stats.verdict(ties, same=True)["verdict"] == "inconclusive"
    # 8 goals only a reaches, 2 only b, 10 both or neither: McNemar's p is the binomial 2 of 10
    a, b = [1] * 8 + [0] * 2 + [1] * 5 + [0] * 5, [0] * 8 + [1] * 2 + [1] * 5 + [0] * 5
    d = stats.paired([a], [b])
    assert d["difference"] == pytest.approx(0.3) and d["mcnemar_p"] == pytest.approx(0.109375)
    assert d["low"] < 0.3 < d["high"]
    # 4 goals only a reaches of 20: the percentile bootstrap lies above 0, McNemar's p is 2 x 0.5^4
    few = stats.paired([[1] * 4 + [0] * 16], [[0] * 20])
    assert few["low"] > 0 and few["mcnemar_p"] == pytest.approx(0.125)
    v = stats.verdict(few)
    assert v["verdict"] == "inconclusive" and "McNemar's exact test gives p = 0.12" in v["why"]
    assert stats.verdict({**few, "low": -few["high"], "high": -few["low"]})["verdict"] == "inconclusive"
    # several seeds: McNemar's test on the goals only one reached, pooled over the seeds
    assert stats.paired([[1, 0], [1, 1]], [[0, 0], [0, 1]])["mcnemar_p"] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="not on the same seeds and goals"):
        stats.paired([a], [b[:-1]])


def test_the_verdict_rule():
    def diff(lo, hi, d=None, goals=20):
        return {"difference": (lo + hi) / 2 if d is None else d, "low": lo, "high": hi, "goals": goals}

    assert stats.verdict(diff(0.05, 0.35))["verdict"] == "holds"
    assert stats.verdict(diff(-0.4, -0.1))["verdict"] == "does not hold"
    # on the paper's side, but below the paper's own effect (door sliding: 0.58 against 0.41)
    low = stats.verdict(diff(0.02, 0.15), paper_effect=0.17)
    assert low["verdict"] == "does not hold" and "below the paper's +0.17" in low["why"]
    assert stats.verdict(diff(0.02, 0.30), paper_effect=0.17)["verdict"] == "holds"
    unsure = stats.verdict(diff(-0.1, 0.3, d=0.1))
    assert unsure["verdict"] == "inconclusive" and "about 80 goals per seed" in unsure["why"]  # 20 x (0.4 / 0.2)^2
    assert "no difference" in stats.verdict(diff(-0.2, 0.2, d=0.0))["why"]
    assert stats.verdict(diff(-0.05, 0.08), same=True)["verdict"] == "holds"
    assert stats.verdict(diff(0.02, 0.2), same=True)["verdict"] == "does not hold"
    assert stats.verdict(diff(-0.3, 0.3), same=True)["verdict"] == "inconclusive"


def test_a_claim_pairs_the_methods_on_the_goals_and_seeds_both_ran():
    import pandas as pd

    from mbold.report import tables

    def row(method, seed, hits):
        return {"method": method, "task": "push", "seed": seed, "per_goal": dict(enumerate(hits))}

    df = pd.DataFrame([row("MBOLD", 0, [1, 1, 1, 0]), row("VF", 0, [0, 0, 1]), row("MBOLD", 1, [1, 0, 1]),
                       row("VF", 1, [0, 0, 0]), row("MBOLD", 2, [1, 1, 1])])  # seed 2: VF did not run
    xs, ys = tables.paired_outcomes(df, "MBOLD", "VF", "push")
    assert xs == [[1, 1, 1], [1, 0, 1]] and ys == [[0, 0, 1], [0, 0, 0]]  # goals 0-2, seeds 0 and 1
    c = tables.claim(df, "push: MBOLD beats VF", "MBOLD", "VF", "push")
    assert c["verdict"] in ("holds", "inconclusive") and "(2 x 3)" in c["ours"]
    assert c["difference"].startswith("+0.67")  # 4 of the 6 paired goals go to MBOLD, none to VF
