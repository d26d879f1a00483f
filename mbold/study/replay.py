"""A run's notebook executed again in a replay, and what it gave beside its record: what
``python -m mbold verify`` and ``python -m mbold requalify`` share.

``played_again(study, run, rec, learners, goals, rows)`` executes the run's notebook with
today's code in a folder of its own (a copy of the preset's records; the models of the
results read where they are, never written) with a replay in its run context
(``mbold.core.context``): every evaluation plays its first ``goals`` goals alone; each
learner whose model's SHA-256 is in ``learners``, and each that keeps no model (Dreamer),
is trained again from its seed for its first ``rows`` rows of training log
(``mbold.learning.train``), and a learner that keeps no model ends the replay there
(``train.ReplayEnd``). ``evaluations`` sets each evaluation's rows beside the record's
(``Replayed``); ``learner_difference`` a learner's rows beside the log kept with its
model, or the record's learning curve.

A goal whose row names this machine's compute path (``mbold.study.machine.label``:
device, kernels, precision, threads) must give its row exactly, or with its floats no
further from the record's than ``ROUNDING``; a goal played on another path counts towards
an agreement rate of its success.
"""
from __future__ import annotations

import json
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from mbold.study.execution import _papermill, environment
from mbold.study.machine import path_of
from mbold.study.manifest import NOTEBOOK, at
from mbold.study.presets import Run
from mbold.study.records import Records

ROUNDING = 1e-8
"""The difference allowed between a float of a goal's row and the same float played again on
the same compute path, relative to the float or to 1 (a row's floats are distances in metres,
of positions of the order of a metre), whichever is larger. Two CPU models that share a
path's label differ in the last bits of MuJoCo's and numpy's arithmetic, and a planner can
carry them on: on an AMD EPYC of CPU family 26, a3's scripted pushing controller ended
0.009359784220956933 from its goal where the record, made on another AMD EPYC with AVX-512
BF16, holds 0.009359784220956827 (1.1e-14 apart), and a2's true-state-cost planner on door
sliding's goal 1 ended 6.233228565521998e-06 from it where the record holds
6.234466400356631e-06 (1.24e-9 m apart, the same success; the run's ten other replayed
items were exact). What a change of code or model makes is many orders larger."""


def rounding(recorded: dict, played: dict) -> float | None:
    """The largest difference of the floats of two rows, relative to the float or to 1
    (``ROUNDING``), where they differ in floats only and by at most ``ROUNDING`` (0.0 for
    equal rows); None where they differ otherwise."""
    a, b = _outcome(recorded), _outcome(played)
    if a.keys() != b.keys():
        return None
    worst = 0.0
    for k, x in a.items():
        y = b[k]
        if x == y:
            continue
        if type(x) is not float or type(y) is not float:
            return None
        d = abs(x - y) / max(abs(x), abs(y), 1.0)
        if not d <= ROUNDING:  # a NaN, or an infinity against a number, is a difference too
            return None
        worst = max(worst, d)
    return worst


@dataclass
class Replayed:
    """One evaluation of one run replayed: its goals' rows as recorded and as played here;
    or, with ``note``, what else was checked of the run (a learner's first rows, a run
    that could not be replayed: ``failed``)."""

    run: str
    evaluation: str
    recorded: list = field(default_factory=list)
    played: list = field(default_factory=list)
    here: str = ""
    note: str = ""
    failed: bool = False

    def same_path(self, row: dict) -> bool:
        return path_of(row.get("machine", "")) == path_of(self.here)

    def exact(self) -> tuple[int, int]:
        """(goals whose row is given exactly, goals on this machine's path)."""
        pairs = self._on_path()
        return sum(_outcome(r) == _outcome(p) for r, p in pairs), len(pairs)

    def _on_path(self) -> list[tuple[dict, dict]]:
        """(recorded, played) of each goal whose row names this machine's path."""
        return [(r, p) for r, p in zip(self.recorded, self.played) if self.same_path(r)]

    def rounded(self) -> list[float]:
        """The relative differences of the goals on this machine's path given to within
        ``ROUNDING`` but not exactly."""
        return [d for r, p in self._on_path() if (d := rounding(r, p))]

    @property
    def ok(self) -> bool:
        """Whether every goal on this machine's path gave its row, exactly or to rounding,
        and nothing failed."""
        return not self.failed and all(rounding(r, p) is not None for r, p in self._on_path())

    def agree(self) -> tuple[int, int]:
        """(goals of another path with the recorded success, goals of another path)."""
        pairs = [(r, p) for r, p in zip(self.recorded, self.played) if not self.same_path(r)]
        return sum(r["success"] == p["success"] for r, p in pairs), len(pairs)

    def line(self) -> str:
        if self.note:
            return f"{'skip' if self.failed and not self.evaluation else 'ok  ' if self.ok else 'DIFF'}  {self.run}" \
                   + (f" {self.evaluation}" if self.evaluation else "") + f": {self.note}"
        (same, on), (agreed, off), near = self.exact(), self.agree(), self.rounded()
        rounded = (f" and {len(near)} to rounding (floats within {max(near):.1e} of the record's)"
                   if near else "")
        parts = ([f"{same}/{on} goals exactly as recorded on this path{rounded}"] if on else []) + (
            [f"success as recorded on {agreed}/{off} goals of {_paths(self.recorded[:len(self.played)], self)}"]
            if off else [])
        head = f"{'ok  ' if self.ok else 'DIFF'}  {self.run} {self.evaluation}: "
        return head + "; ".join(parts + self.first_difference())

    def first_difference(self) -> list[str]:
        """Where the first goal on this path that gave neither its row nor its row to rounding
        differs: each value recorded, then as played here."""
        for r, p in self._on_path():
            if rounding(r, p) is None:
                return [f"goal {r.get('goal')}: " + difference(r, p)]
        return []


def difference(recorded: dict, played: dict) -> str:
    """How two rows differ: each value recorded, then as played here."""
    a, b = _outcome(recorded), _outcome(played)
    return ", ".join(f"{k} {a.get(k)!r} recorded, {b.get(k)!r} here" for k in sorted(a.keys() | b.keys())
                     if a.get(k) != b.get(k))


def _paths(rows: list, replay: Replayed) -> str:
    seen = sorted({path_of(r.get("machine", "")) or "a path not named" for r in rows if not replay.same_path(r)})
    return "another path (" + "; ".join(seen) + ")"


def _outcome(row: dict) -> dict:
    return {k: v for k, v in row.items() if k != "machine"}


def threads(rec: dict) -> int:
    """The torch threads the record's run computed with, which its replay computes with."""
    return int((rec.get("machine") or {}).get("torch_threads") or 1)


def evaluations(run: Run, rec: dict, played: dict | None, goals: int, here: str) -> list[Replayed]:
    """Each evaluation of the run's notebook (its declaration's ``outcomes``) that the record
    holds: its first ``goals`` rows as recorded and as ``played`` (the replay's record)."""
    out = []
    for path, _ in NOTEBOOK[run.notebook].outcomes.values():
        recorded = at(rec, path)
        if recorded is not None:
            now = (at(played or {}, path) or {}).get("per_goal", [])
            out.append(Replayed(run.stem, path or "record", recorded.get("per_goal", [])[:goals], now, here=here))
    return out


def learner_difference(entry: dict, rec: dict) -> tuple[str, str]:
    """(what the replayed learner is called, "" or its first difference): its replayed rows
    against the rows kept beside its model, or, for a learner that keeps none, against a
    learning curve of ``rec`` that holds them."""
    played = entry["played"]
    if entry.get("sha256"):
        listed = [m["path"] for m in rec.get("models") or [] if m["sha256"] == entry["sha256"]]
        name = f"learner {listed[0] if listed else entry['today']}"
        for kept, now in zip(entry["kept"], played):
            for k, v in kept.items():
                if v is not None and not _close(v, now.get(k)):
                    return name, f"update {kept.get('update')}: {k} {v!r} kept, {now.get(k)!r} now"
        return name, "" if len(entry["kept"]) == len(played) else f"{len(entry['kept'])} rows kept, {len(played)} now"
    name = f"learner {entry['learner']}"
    for curve in _curves(rec):
        ups, metric = curve["update"][:len(played)], curve["metric"]
        if ups == [r["update"] for r in played] and all(metric in r for r in played):
            diff = [(u, v, r[metric]) for u, v, r in zip(ups, curve["value"], played) if not _close(v, r[metric])]
            return name, "" if not diff else f"update {diff[0][0]}: {metric} {diff[0][1]!r} recorded, {diff[0][2]!r} now"
    return name, f"no learning curve of the record has its first {len(played)} rows"


def _close(a, b) -> bool:
    if a == b:
        return True
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (a, b)):
        return False
    return abs(a - b) <= ROUNDING * max(abs(a), abs(b))


def _curves(value):
    """Every learning curve (``train.curve``) in a record."""
    if isinstance(value, dict):
        if {"metric", "update", "value"} <= value.keys():
            yield value
        for v in value.values():
            yield from _curves(v)


def played_again(study, run: Run, rec: dict, learners: list, goals: int, rows: int):
    """The run's notebook executed again in a replay (module docstring): (its record, or None
    where it ended at a learner that is not kept; what its learners replayed and read;
    whether it ended so)."""
    preset = run.preset
    with tempfile.TemporaryDirectory(prefix=f"replay-{run.stem}-") as tmp:
        base = Path(tmp) / "results" / preset
        shutil.copytree(study.results / preset / "records", base / "records")
        if (study.results / preset / "models").exists():
            (base / "models").symlink_to((study.results / preset / "models").resolve(), target_is_directory=True)
        records = Records(Path(tmp) / "results", study.root)
        nb_path, _ = records.paths(run)
        rec_path = base / "records" / f".{run.stem}.replay.json"
        out_path = Path(tmp) / "replay.jsonl"
        out_path.touch()
        replay = {"goals": goals, "rows": rows, "learners": list(learners), "code": rec.get("code") or {},
                  "out": str(out_path)}
        params = {**run.params, "preset": preset, "results_dir": base, "record_path": rec_path,
                  "task": run.task, "seed": run.seed}
        ended = False
        with environment(MBOLD_REPLAY=json.dumps(replay), OMP_NUM_THREADS=str(threads(rec))):
            try:
                played, _ = _papermill(run.notebook, run.source.read_text(), params, nb_path, rec_path, records,
                                       progress=False)
            except Exception as e:
                if getattr(e, "ename", None) != "ReplayEnd":
                    raise
                played, ended = None, True
        entries = [json.loads(line) for line in out_path.read_text().splitlines() if line.strip()]
    return played, entries, ended
