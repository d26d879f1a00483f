"""What a notebook's record holds: its keys and their types, checked before the runner
seals it.

A notebook's record is the mapping its last cell gives ``Session.close`` with the
session's ``figures`` and ``resources``. Its declaration's ``record``
(``mbold.study.manifest.Notebook``, the notebook's cell tagged ``study``, built of the
blocks below) names every key of it and the type of its value: each must be there (a
key ending in ``?`` may be absent) and no other; ``None`` in a type's tuple lets the
value be None. Every ``outcomes`` path of the declaration that the record holds is an
``OUTCOME``, its per-goal rows each with the goal's index and its success. The tables
and the website read a record by these keys and the declaration's paths, never by a
label.
"""
from __future__ import annotations

import re

from mbold.study import manifest

NUMBER = (int, float)
OUTCOME = {"success_rate": NUMBER, "n_goals": int, "mean_final_distance": NUMBER,
           "success_rate_every_box?": NUMBER}  # mbold.evaluate.summarise (every box: pushing's)
ON_GOALS = {**OUTCOME, "per_goal": list}
PLANNED = {**ON_GOALS, "execute": int, "planner": dict, "seconds": NUMBER, "seconds_per_plan": NUMBER}  # cem.run_on_goals
SESSION = {"figures": list, "resources": dict, "models": list}  # what the session adds
TRAINED = {"config": dict, "train_seconds": NUMBER, "learning_curve": dict}
DISTANCE = {**TRAINED, "diagnostics": dict}
def today(record: dict) -> dict:
    """A record of older code with today's keys: the a2 notebook's ``runs`` were keyed
    by their labels, ``"mbold (replan every 6)"`` (the planner's own replanning, now
    ``mbold``) and ``"mbold (replan every 13)"`` (now ``replan_13``)."""
    runs = record.get("runs")
    if record.get("notebook") != "a2_mpc" or not isinstance(runs, dict) or "mbold" in runs:
        return record
    execute, renamed = record.get("planner", {}).get("execute"), {}
    for label, run in runs.items():
        every = re.fullmatch(r"mbold \(replan every (\d+)\)", label)
        renamed["mbold" if every and int(every[1]) == execute else f"replan_{every[1]}" if every else label] = run
    return {**record, "runs": renamed}


class RecordError(ValueError):
    """A record that is not what its notebook's schema says."""


def check(notebook: str, record: dict) -> None:
    """A ``RecordError`` naming every key of ``record`` that its notebook's schema (its
    declaration's ``record``, and ``SESSION`` but for the tables) does not allow, or misses."""
    declared = manifest.NOTEBOOK[notebook]
    wrong = _wrong(record, {**declared.record, **({} if declared.study_wide else SESSION)})
    for method, (path, _) in declared.outcomes.items():
        found = manifest.at(record, path)
        if found is not None:
            where = path or "the record"
            wrong += [f"{where} ({method}): {w}" for w in _wrong(found, ON_GOALS, extra=True)]
            wrong += [f"{where} ({method}): per_goal[{i}] {w}" for i, row in enumerate(found.get("per_goal") or [])
                      for w in _row(row)]
    if wrong:
        raise RecordError(f"{notebook}'s record is not its schema's (notebooks/{notebook}.py, its cell tagged 'study'): " + "; ".join(wrong[:8])
                          + (f"; and {len(wrong) - 8} more" if len(wrong) > 8 else ""))


def _wrong(values: dict, schema: dict, extra: bool = False) -> list[str]:
    """What of ``values`` the ``schema`` does not allow (other keys too, unless ``extra``)."""
    if not isinstance(values, dict):
        return [f"is a {type(values).__name__}, not a mapping"]
    out = []
    for key, kind in schema.items():
        name = key.rstrip("?")
        if name not in values:
            if not key.endswith("?"):
                out.append(f"{name!r} is missing")
            continue
        kinds = kind if isinstance(kind, tuple) else (kind,)
        value = values[name]
        if not (value is None and None in kinds) and not isinstance(value, tuple(k for k in kinds if k is not None)):
            out.append(f"{name!r} is a {type(value).__name__}, not {' or '.join(_name(k) for k in kinds)}")
        elif isinstance(value, bool) and bool not in kinds:
            out.append(f"{name!r} is a bool, not {' or '.join(_name(k) for k in kinds)}")
    if not extra:
        out += [f"{k!r} is not in the schema" for k in values if k not in {s.rstrip('?') for s in schema}]
    return out


def _row(row) -> list[str]:
    if not isinstance(row, dict):
        return [f"is a {type(row).__name__}, not a mapping"]
    out = []
    if not isinstance(row.get("goal"), int) or isinstance(row.get("goal"), bool):
        out.append("has no integer 'goal'")
    if not isinstance(row.get("success"), bool):
        out.append("has no boolean 'success'")
    return out


def _name(kind) -> str:
    return "None" if kind is None else kind.__name__
