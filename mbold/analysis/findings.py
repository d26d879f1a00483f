"""The sentences that judge a run, rendered from its record and the records it read.

A notebook prints them from the record it has just written; the website's findings
page renders them again from the committed records, so both say what today's
statistics (``mbold.analysis.stats``) make of the same per-goal outcomes. No record
keeps them: a change to the statistics or to these sentences changes the tables, the
findings and the website, never a run (``mbold.study.provenance.JUDGING``).

Each notebook's sentences are its declaration's ``said(task, record, upstream)`` (its
cell tagged ``study``: ``mbold.study.manifest``): ``record`` is the run's record (what
its notebook gave ``Session.close``, or the sealed file), ``upstream`` the records it
read, by notebook name (``a2_mpc``, ``a1_distance``, ...), each with today's keys
(``mbold.study.schema.today``). ``beside`` and ``mbold_rows`` here are what several
notebooks' sentences share.
"""
from __future__ import annotations

from mbold.analysis import compare


def mbold_rows(up: dict) -> list[dict]:
    """MBOLD's per-goal rows in the a2 record a run read."""
    return compare.mbold_run(up["a2_mpc"])["per_goal"]


def beside(label: str, diagnosed: bool = False, ahead=lambda task: True, then: str = ""):
    """The sentences of a method planned beside MBOLD on its goals (``compare.beside_mbold``),
    with its diagnostics beside the Q-distance's where ``diagnosed``; ``ahead(task)``: whether
    the paper has MBOLD ahead of it on ``task``; ``then``: what follows the verdict."""
    def say(task: str, r: dict, up: dict) -> list[str]:
        diag = (r["diagnostics"], up["a1_distance"]["diagnostics"]) if diagnosed else (None, None)
        return [compare.beside_mbold(label, task, r["per_goal"], mbold_rows(up), *diag,
                                     paper_has_mbold_ahead=ahead(task)) + then]
    return say
