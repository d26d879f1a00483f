"""The sentences that judge a run, rendered from its record and the records it read.

A notebook prints them from the record it has just written; the website's findings
page renders them again from the committed records, so both say what today's
statistics (``mbold.analysis.stats``) make of the same per-goal outcomes. No record
keeps them: a change to the statistics or to these sentences changes the tables, the
findings and the website, never a run (``mbold.study.provenance.JUDGING``).

``said(notebook, task, record, upstream)``: ``record`` is the run's record (what its
notebook gave ``Session.close``, or the sealed file), ``upstream`` the records it read,
by notebook name (``a2_mpc``, ``a1_distance``, ...), each with today's keys
(``mbold.study.schema.today``).
"""
from __future__ import annotations

from mbold.analysis import compare


def _a2(task: str, r: dict, up: dict) -> list[str]:
    main, v = r["runs"]["mbold"], r["video"]
    n, rows = main["n_goals"], main["per_goal"]
    scripted = up["a3_environments"]["controllers"]["scripted"]["per_goal"][:n]
    gain = sum(a - b for a, b in zip(v["psnr"], v["psnr_copy"])) / len(v["psnr"])
    said = [f"MBOLD reaches {compare.rate(rows)} of {n} {task} goals; the scripted controller, which reads the true "
            f"state, {compare.rate(scripted)}.",
            f"The video model's open-loop predictions are {gain:+.1f} dB PSNR against copying the last frame (mean "
            f"over the 13 steps; {v['psnr'][-1]:.1f} against {v['psnr_copy'][-1]:.1f} dB at the 13th)."]
    if v.get("ranking"):
        q, px = v["ranking"]["learned distance"], v["ranking"]["pixel cost"]
        said.append(f"On {q['starts']} validation start states the model ranks CEM's samples as the simulator does "
                    f"with a rank correlation of {q['mean_spearman']:.2f} under the learned distance "
                    f"({px['mean_spearman']:.2f} under the pixel cost); its best sequence is among the simulator's "
                    f"best {q['top']} in {q['best_in_top_rate']:.0%} of them ({px['best_in_top_rate']:.0%}).")
    if "replan_13" in r["runs"]:
        execute, r13 = r["planner"]["execute"], r["runs"]["replan_13"]["per_goal"]
        said.append(f"Replanning every {execute} steps: {compare.rate(rows)}; every 13: {compare.rate(r13)}. "
                    + compare.judged(f"replanning every {execute} steps beats every 13", str(execute), "13",
                                     compare.paired(rows, r13)))
    if r.get("ladder"):
        said.append(compare.ladder_sentence(task, r["ladder"]))
    return said


def _mbold(up: dict) -> list[dict]:
    return compare.mbold_run(up["a2_mpc"])["per_goal"]


def _beside(label: str, diagnosed: bool = False, ahead=lambda task: True, then: str = ""):
    """The sentence of a method planned beside MBOLD on its goals (``compare.beside_mbold``),
    with its diagnostics beside the Q-distance's where ``diagnosed``; ``ahead(task)``: whether
    the paper has MBOLD ahead of it on ``task``; ``then``: what follows the verdict."""
    def say(task: str, r: dict, up: dict) -> list[str]:
        diag = (r["diagnostics"], up["a1_distance"]["diagnostics"]) if diagnosed else (None, None)
        return [compare.beside_mbold(label, task, r["per_goal"], _mbold(up), *diag,
                                     paper_has_mbold_ahead=ahead(task)) + then]
    return say


def _b1(task: str, r: dict, up: dict) -> list[str]:
    return [f"RIG reaches {r['success_rate']:.0%} of all {r['n_goals']} {task} goals after "
            f"{r['throughput']['env_steps']:,} online steps. " + compare.beside_mbold("RIG", task, r["per_goal"],
                                                                                     _mbold(up))]


def _b2(task: str, r: dict, up: dict) -> list[str]:
    main, runs = r["runs"]["pixel_mse"], r["runs"]
    return [f"Dreamer (pixel MSE reward) reaches {main['success_rate']:.0%} of all {main['n_goals']} {task} goals"
            + (f", with the end-effector reward {runs['ee_distance']['success_rate']:.0%}" if "ee_distance" in runs
               else "")
            + f", after {main['config']['iterations']:,} updates. "
            + compare.beside_mbold("Dreamer", task, main["per_goal"], _mbold(up))]


def _b3(task: str, r: dict, up: dict) -> list[str]:
    return [f"GCBC reaches {r['success_rate']:.0%} of all {r['n_goals']} {task} goals. "
            + compare.beside_mbold("GCBC", task, r["per_goal"], _mbold(up))]


def _b4(task: str, r: dict, up: dict) -> list[str]:
    return [f"SoRB reaches {r['success_rate']:.0%} of all {r['n_goals']} {task} goals (GCBC alone "
            f"{up['b3_gcbc']['success_rate']:.0%}); in the first episode it headed for a graph waypoint on "
            f"{r['via_graph']:.0%} of the steps. "
            + compare.beside_mbold("SoRB", task, r["per_goal"], _mbold(up), r["diagnostics"],
                                   up["a1_distance"]["diagnostics"])]


def _c3(task: str, r: dict, up: dict) -> list[str]:
    planner = _mbold(up)
    n = len(planner)
    qp, actor = r["runs"]["q_policy"]["per_goal"][:n], r["runs"]["mbold_actor"]["per_goal"][:n]
    return [f"On the same {n} {task} goals: MBOLD's planner {compare.rate(planner)}, the random-shooting Q-policy "
            f"{compare.rate(qp)}, MBOLD's actor {compare.rate(actor)}. The paper's order, planner first, then the "
            "Q-policy, the actor last: "
            + compare.judged("the planner beats the Q-policy", "planner", "Q-policy", compare.paired(planner, qp))
            + " " + compare.judged("the Q-policy beats the actor", "Q-policy", "actor", compare.paired(qp, actor))]


def _a1_ablations(task: str, r: dict, up: dict) -> list[str]:
    runs, n = r["runs"], r["n_goals"]
    mbold = _mbold(up)[:n]
    said = []
    if "no_cql" in runs:  # the paper, door sliding: 41% without CQL, 58% with
        p = compare.paired(mbold, runs["no_cql"]["per_goal"],
                           paper_effect=compare.CQL_EFFECT_DOOR if task == "door" else None)
        said.append(f"On {n} {task} goals without CQL {compare.rate(runs['no_cql']['per_goal'])}, with it "
                    f"{compare.rate(mbold)} (paper, door sliding: 41% and 58%). "
                    + compare.judged("CQL raises success", "with", "without", p))
    if "rewards_0_1" in runs:
        p = compare.paired(runs["rewards_0_1"]["per_goal"], mbold, same=True)
        said.append(f"Rewards (0, 1) {compare.rate(runs['rewards_0_1']['per_goal'])} against (1, 10) "
                    f"{compare.rate(mbold)}. " + compare.judged("the two reward schemes do the same", "(0, 1)",
                                                                 "(1, 10)", p))
    return said


SAID = {
    "a2_mpc": _a2,
    "a1_ablations": _a1_ablations,
    "b1_rig": _b1,
    "b2_dreamer": _b2,
    "b3_gcbc": _b3,
    "b4_sorb": _b4,
    "b5_visual_foresight": _beside("Visual Foresight", ahead=lambda task: task != "reach", then=(
        " The same video model and planner: the Q-distance against the pixel distance.")),
    "c1_vae_distance": _beside("the VAE latent distance", diagnosed=True),
    "c2_temporal_distance": _beside("the temporal regression", diagnosed=True),
    "c3_q_policy": _c3,
}
"""Each judged notebook's sentences: (task, record, upstream) -> sentences."""


def said(notebook: str, task: str, record: dict, upstream: dict[str, dict]) -> list[str]:
    """The sentences that judge ``notebook``'s run of ``task`` (none for a notebook
    that judges nothing: a1_distance, a3_environments, tables)."""
    say = SAID.get(notebook)
    return say(task, record, upstream) if say else []

