"""What a notebook says of its own outcomes beside another method's, on the goals
both ran: each rate with its 95% interval, each comparison as a paired difference
with its interval and the verdict of ``mbold.analysis.stats``.

The notebooks use this module; the tables notebook uses ``mbold.report.tables``, so a
change to how the tables are laid out leaves every other run's record up to date.
Outcomes are per-goal rows of ``mbold.evaluate`` (their ``success``), in the order
of the test goals, so two methods' first ``n`` rows are the same ``n`` goals.
"""
from __future__ import annotations

from mbold.analysis import stats

CQL_EFFECT_DOOR = 0.58 - 0.41  # the paper's A.1 ablation, door sliding: 41% of goals without CQL, 58% with


def mbold_run(a2_record: dict) -> dict:
    """MBOLD's own run in an a2 record: the one that replans as the planner's settings
    say (``replan_13`` beside it is A.2's replanning ablation)."""
    return a2_record["runs"]["mbold"]


def successes(rows: list[dict]) -> list[int]:
    return [int(bool(r["success"])) for r in rows]


def rate(rows: list[dict]) -> str:
    """``rows``' success rate with its Wilson interval: ``40% [22%, 61%]``."""
    r = stats.rate([successes(rows)])
    return f"{r['rate']:.0%} [{r['low']:.0%}, {r['high']:.0%}]"


def paired(a_rows: list[dict], b_rows: list[dict], paper_effect: float | None = None, same: bool = False) -> dict:
    """a - b on the goals both ran (the first ``min(len(a), len(b))``): ``stats.paired``
    with the verdict on "a beats b" (or, with ``same``, "a and b do the same")."""
    n = min(len(a_rows), len(b_rows))
    if n == 0:
        raise ValueError("compare.paired: no goal that both methods ran")
    diff = stats.paired([successes(a_rows[:n])], [successes(b_rows[:n])])
    return {**diff, **stats.verdict(diff, paper_effect=paper_effect, same=same)}


def difference(a: str, b: str, p: dict) -> str:
    """``p`` (``paired``) in words: ``MBOLD - RIG: +0.30 [+0.05, +0.55], sign-flip p = 0.03``."""
    return f"{a} - {b}: {p['difference']:+.2f} [{p['low']:+.2f}, {p['high']:+.2f}], sign-flip {stats.p_text(p['p'])}"


def judged(statement: str, a: str, b: str, p: dict) -> str:
    """A statement with its verdict and why: ``"MBOLD beats RIG": holds (MBOLD - RIG: ...; the interval ...).``"""
    return f'"{statement}": {p["verdict"]} ({difference(a, b, p)}; {p["why"]}).'


def beside_mbold(label: str, task: str, ours: list[dict], mbold: list[dict], diag: dict | None = None,
                 mbold_diag: dict | None = None, paper_has_mbold_ahead: bool = True) -> str:
    """A method's outcomes (``ours``) beside MBOLD's on the goals both ran, and, for a
    learned cost, its A.1 diagnostics beside the Q-distance's; then the verdict on
    "MBOLD beats it" (as the paper has it, where it does)."""
    n = min(len(ours), len(mbold))
    said = f"On the same {n} {task} goals {label} reaches {rate(ours[:n])}, MBOLD {rate(mbold[:n])}"
    if diag is not None and mbold_diag is not None:
        said += (f"; Spearman {diag['spearman']:.2f} against {mbold_diag['spearman']:.2f}, AUC against negatives "
                 f"{diag['auc_future_vs_negative']:.2f} against {mbold_diag['auc_future_vs_negative']:.2f}")
    statement = f"MBOLD beats {label}" + (", as in the paper" if paper_has_mbold_ahead else "")
    return said + ". " + judged(statement, "MBOLD", label, paired(mbold, ours))


LADDER_STAGES = (("the learned distance", "simulator_true_cost", "simulator_learned_distance"),
                 ("the video model", "simulator_learned_distance", "video_learned_distance"))


def ladder_sentence(task: str, ladder: dict) -> str:
    """The a2 ladder in words: each rung's rate with its interval, the goals each stage
    loses ((i) - (ii) the learned distance, (ii) - (iii) the video model) as paired
    differences, and, with rung (v), the learned distance against the pixel cost with
    the true simulator."""
    rows = {k: v["per_goal"] for k, v in ladder.items() if isinstance(v, dict)}
    said = (f"On the first {ladder['goals']} {task} goals the planner's ceiling (true simulator, true-state cost) "
            f"reaches {rate(rows['simulator_true_cost'])}, the true simulator with the learned distance "
            f"{rate(rows['simulator_learned_distance'])}, MBOLD (video model, learned distance) "
            f"{rate(rows['video_learned_distance'])}.")
    for stage, upper, lower in LADDER_STAGES:
        p = paired(rows[upper], rows[lower])
        said += f" {stage.capitalize()} loses {p['difference']:+.2f} of the goals [{p['low']:+.2f}, {p['high']:+.2f}]."
    if "simulator_pixel_cost" in rows:
        p = paired(rows["simulator_learned_distance"], rows["simulator_pixel_cost"])
        said += (f" With the true simulator the pixel cost reaches {rate(rows['simulator_pixel_cost'])}: "
                 + judged("the learned distance beats the pixel cost", "learned", "pixel", p))
    return said
