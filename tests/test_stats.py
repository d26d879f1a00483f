"""mbold.analysis.stats on hand-made outcomes whose answers are known: Wilson's interval, the
bootstrap over goals, the paired difference with the sign-flip test, and the verdict
rule; and the rule calibrated on simulated goal-driven outcomes."""
import numpy as np
import pytest

from mbold.analysis import stats


def test_one_seed_gets_wilsons_interval():
    r = stats.rate([[1] * 18 + [0] * 2])
    assert r["rate"] == 0.9 and r["method"] == "Wilson"
    assert (round(r["low"], 3), round(r["high"], 3)) == (0.699, 0.972)  # Wilson, 18 of 20
    assert stats.wilson(0, 20)[0] == 0.0 and round(stats.wilson(0, 20)[1], 3) == 0.161


def test_several_seeds_get_a_bootstrap_over_goals_of_each_goals_mean():
    seeds = [[1, 0] * 10, [0, 1] * 10, [1, 1, 0, 0] * 5]  # 30 of 60; per goal 2/3 or 1/3
    r = stats.rate(seeds)
    assert r["rate"] == 0.5 and r["seeds"] == 3 and r["goals"] == 20 and r["method"].startswith("bootstrap over goals")
    # 20 goal means of 1/3 or 2/3: the normal approximation's half-width is 1.96 * (1/6) / sqrt(20) = 0.073
    assert r["low"] < 0.5 < r["high"] and r["high"] - r["low"] == pytest.approx(0.146, abs=0.03)
    assert stats.rate(seeds) == r  # a fixed generator: the same interval every time
    # the same goals hard in every seed: as wide as one seed's 20 goals, not three seeds' 60 outcomes
    same = stats.rate([[1, 0] * 10] * 3)
    assert same["high"] - same["low"] == pytest.approx(stats.rate([[1, 0] * 10])["high"] - stats.rate(
        [[1, 0] * 10])["low"], abs=0.06) and same["high"] - same["low"] > 0.35
    every = stats.rate([[1] * 20] * 3)  # constant outcomes: Wilson's over the 20 goals (a bootstrap has no width)
    assert every["method"] == "Wilson over goals" and every["high"] == 1.0
    assert every["low"] == pytest.approx(stats.wilson(20, 20)[0])
    assert list(stats.per_goal([[1, 0, 1], [0, 0]])) == [0.5, 0.0, 1.0]  # a seed that ran fewer goals


def test_a_paired_difference_and_the_sign_flip_test():
    d = stats.paired([[1] * 20], [[0] * 20])
    assert d["difference"] == 1.0 and d["high"] == 1.0 and d["low"] == pytest.approx(0.839 - 0.161, abs=1e-3)
    assert d["p"] < 0.001 and d["test"] == stats.TEST  # 2^20 sign flips, drawn: about 2 / 10,001
    assert stats.verdict(d)["verdict"] == "holds"
    ties = stats.paired([[0] * 4], [[0] * 4])  # four ties say little: no zero-width interval
    assert ties["difference"] == 0.0 and ties["low"] == pytest.approx(-0.49, abs=0.01) == -ties["high"]
    assert stats.verdict(ties, same=True)["verdict"] == "inconclusive"
    # 8 goals only a reaches, 2 only b, 10 both or neither: 2^10 flips, exact: 2 x (1 + 10 + 45) / 1024
    a, b = [1] * 8 + [0] * 2 + [1] * 5 + [0] * 5, [0] * 8 + [1] * 2 + [1] * 5 + [0] * 5
    d = stats.paired([a], [b])
    assert d["difference"] == pytest.approx(0.3) and d["p"] == pytest.approx(0.109375)
    assert d["low"] < 0.3 < d["high"]
    # 4 goals only a reaches of 20: the percentile bootstrap lies above 0, the sign-flip p is 2 x 0.5^4
    few = stats.paired([[1] * 4 + [0] * 16], [[0] * 20])
    assert few["low"] > 0 and few["p"] == pytest.approx(0.125)
    v = stats.verdict(few)
    assert v["verdict"] == "inconclusive" and "the sign-flip test gives p = 0.12" in v["why"]
    assert stats.verdict({**few, "low": -few["high"], "high": -few["low"]})["verdict"] == "inconclusive"
    # several seeds: one goal, the same in both seeds, is one goal: either sign as likely
    assert stats.paired([[1, 0], [1, 1]], [[0, 0], [0, 1]])["p"] == pytest.approx(1.0)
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
    assert unsure["verdict"] == "inconclusive" and "about 80 goals" in unsure["why"]  # 20 x (0.4 / 0.2)^2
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


# The calibration's simulation (mbold.analysis.calibration): goal-driven outcomes, as on
# this study's goals. Each of GOALS goals is easy for a method with probability EASY (drawn
# for each method on its own), and an easy goal is reached with probability P_EASY in each
# seed, a hard one with P_HARD; the seeds share the goals. TRIALS studies per setting.
# Change them here.
GOALS, TRIALS, P_EASY, P_HARD, EASY, SHIFT = 100, 200, 0.95, 0.05, 0.5, 0.05


@pytest.mark.parametrize("seeds", [1, 3])
def test_the_verdict_rule_decides_a_difference_that_is_not_there_in_about_5_percent_of_studies(seeds):
    """Two methods with the same share of easy goals: "a beats b" holds or does not hold
    (a decision either way) in at most about 5% of the studies, at one seed and at
    three seeds on the same goals (the seeds' 300 outcomes counted as 300 goals decided
    in 19% at three seeds)."""
    from mbold.analysis import calibration

    wrong = calibration.false_decisions(np.random.default_rng(seeds), TRIALS, seeds, GOALS, EASY, P_EASY, P_HARD)
    assert wrong <= 0.08  # 5% nominal; 0.08 is 2 standard errors above it at 200 studies


def test_the_interval_of_a_known_difference_covers_it_in_about_95_percent_of_studies():
    """Method a finds 5 more goals in 100 easy than b (a true difference of
    0.9 x 0.05 = 0.045 in success): its interval at three seeds covers 0.045 in at least
    about 93% of the studies (the stratified interval of goal-seed pairs did in 77%)."""
    from mbold.analysis import calibration

    covered, width = calibration.coverage(np.random.default_rng(7), TRIALS, 3, GOALS, EASY, SHIFT, P_EASY, P_HARD)
    assert covered >= 0.91 and width < 0.4  # 95% nominal; 0.91 leaves 2.5 standard errors at 200 studies


def test_the_share_of_a_loss_a_gain_recovers_resamples_the_goals_together():
    """Of 40 goals, a loss on 20 (one seed) of which a gain recovers 10: a share of a half, its
    interval about it; a loss of zero has no share, and no resample of it is counted."""
    loss = [[1.0] * 20 + [0.0] * 20]
    gain = [[1.0] * 10 + [0.0] * 30]
    got = stats.share(gain, loss)
    assert got["share"] == 0.5 and 0.25 < got["low"] < 0.5 < got["high"] < 0.75 and got["undefined"] == 0
    assert stats.share(gain, [[0.0] * 40])["share"] is None
    with pytest.raises(ValueError, match="not on the same goals"):
        stats.share(gain, [[1.0] * 39])
