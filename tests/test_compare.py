"""What the notebooks say beside MBOLD, on hand-made outcomes whose answer is known."""
import pytest

from mbold.analysis import compare


def goals(*ok):
    return [{"goal": i, "success": bool(x)} for i, x in enumerate(ok)]


def test_a_clear_lead_holds_and_a_tie_is_inconclusive():
    d = {"spearman": 0.5, "auc_future_vs_negative": 0.9}
    ours, mbold = goals(*[0] * 30), goals(*[1] * 20, *[0] * 10)  # MBOLD alone reaches 20 of 30
    s = compare.beside_mbold("the VAE distance", "door", ours, mbold, d, {"spearman": 0.6, "auc_future_vs_negative": 0.95})
    assert s.startswith("On the same 30 door goals the VAE distance reaches 0% [0%, 11%], MBOLD 67% [49%, 81%]; "
                        "Spearman 0.50 against 0.60, AUC against negatives 0.90 against 0.95. ")
    assert '"MBOLD beats the VAE distance, as in the paper": holds (MBOLD - the VAE distance: +0.67 [' in s
    tie = compare.beside_mbold("GCBC", "push", goals(*[0] * 30), goals(*[0] * 30), paper_has_mbold_ahead=False)
    # no goal reached by one alone: the interval from the Wilson bounds of 0 in 30 on both sides
    assert '"MBOLD beats GCBC": inconclusive (MBOLD - GCBC: +0.00 [-0.11, +0.11], sign-flip p = 1;' in tie


def test_methods_are_paired_on_the_goals_both_ran():
    p = compare.paired(goals(1, 1, 0, 0, 1, 1, 1, 1), goals(0, 1, 0, 0))  # the first four goals only
    assert p["goals"] == 4 and p["difference"] == pytest.approx(0.25)
    assert p["p"] == pytest.approx(1.0)  # one goal reached by one alone: either sign as likely
    assert p["verdict"] == "inconclusive"
    with pytest.raises(ValueError, match="no goal that both methods ran"):
        compare.paired(goals(1), [])


def test_the_paper_effect_decides_against_a_small_gain():
    # +0.05 on 100 goals, far tighter than 0.17: the interval lies below the paper's effect
    a, b = goals(*[1] * 55, *[0] * 45), goals(*[1] * 50, *[0] * 50)
    p = compare.paired(a, b, paper_effect=compare.CQL_EFFECT_DOOR)
    assert p["high"] < compare.CQL_EFFECT_DOOR and p["verdict"] == "does not hold"
    assert compare.paired(a, b)["verdict"] != "does not hold"


def test_the_ladder_in_words():
    ladder = {"goals": 4, "simulator_true_cost": {"per_goal": goals(1, 1, 1, 1)},
              "simulator_learned_distance": {"per_goal": goals(1, 1, 0, 0)},
              "video_learned_distance": {"per_goal": goals(1, 0, 0, 0)},
              "simulator_pixel_cost": {"per_goal": goals(0, 0, 0, 0)}}
    said = compare.ladder_sentence("push", ladder)
    assert "ceiling (true simulator, true-state cost) reaches 100% [51%, 100%]" in said
    assert "The learned distance loses +0.50 of the goals [" in said
    assert "The video model loses +0.25 of the goals [" in said
    assert "the pixel cost reaches 0% [0%, 49%]" in said
    assert '"the learned distance beats the pixel cost": inconclusive (learned - pixel: +0.50 [' in said
    del ladder["simulator_pixel_cost"]  # a record from before rung (v)
    assert "pixel" not in compare.ladder_sentence("push", ladder)


def test_mbold_run_is_the_one_that_replans_as_the_planner_says():
    r = {"planner": {"execute": 6}, "runs": {"replan_13": {"execute": 13, "success_rate": 0.3},
                                             "mbold": {"execute": 6, "success_rate": 0.1}}}
    assert compare.mbold_run(r)["success_rate"] == 0.1


def test_the_findings_are_rendered_from_records_by_todays_statistics(monkeypatch):
    from mbold.analysis import stats
    from mbold.study.manifest import NOTEBOOK

    rows = goals(*[1] * 12, *[0] * 8)
    gcbc = {"success_rate": 0.2, "n_goals": 20, "per_goal": goals(*[1] * 4, *[0] * 16)}
    upstream = {"a2_mpc": {"runs": {"mbold": {"per_goal": rows, "n_goals": 20}}}}
    [said] = NOTEBOOK["b3_gcbc"].said("push", gcbc, upstream)
    assert said.startswith("GCBC reaches 20% of all 20 push goals. On the same 20 push goals GCBC reaches 20% [")
    assert '"MBOLD beats GCBC, as in the paper": holds (MBOLD - GCBC: +0.40' in said
    monkeypatch.setattr(stats, "verdict", lambda diff, **kw: {"verdict": "inconclusive", "why": "a changed rule"})
    [again] = NOTEBOOK["b3_gcbc"].said("push", gcbc, upstream)
    assert '"MBOLD beats GCBC, as in the paper": inconclusive (' in again and again.endswith("a changed rule).")
    assert NOTEBOOK["a1_distance"].said is None  # it judges nothing
