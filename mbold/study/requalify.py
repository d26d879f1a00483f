"""Requalification: a run whose library code alone changed since its record ran is
checked by replay with today's code instead of being run again.

    python -m mbold requalify --preset cpu [--goals 2] [--rows 2] [--notebook NAME ...]
                              [--tasks T ...] [--seeds S ...] [--results DIR] [--for 1h]

``plan`` lists such a run as ``requalify`` (its parameters, notebook source and the
records it reads are those of its record; only digests of ``mbold`` modules differ).
For each, in execution order, its notebook is executed again with today's code in a
folder of its own (a copy of the preset's records; the models of the results read
where they are, never written), with a replay in its run context
(``mbold.core.context``): every evaluation plays its first ``goals`` goals alone, and
every learner whose model the run made (the first run in execution order whose record
lists it), or that keeps no model (Dreamer), is trained again from its seed for its
first ``rows`` rows of training log (``mbold.learning.train``). Then

- each evaluation's rows (the ``outcomes`` of its notebook's manifest) are compared
  with the record's first ``goals``, on this machine's compute path only, exactly or
  to ``verify.ROUNDING``;
- each learner's rows with the rows of the log kept beside its model, or, where it
  keeps none, with the learning curve of the record that holds them, wherever its
  first rows were trained (the records do not say).

What was compared is kept in ``results/<preset>/requalify/<run>.json`` for today's
fingerprint, so that a run whose goals were played on two compute paths is
requalified over two machines (``MBOLD_FLOAT32_AVX2=1`` makes a CPU with native
bfloat16 compute the float32/AVX2 path). Once every item of a run is replayed and
equal, its record is sealed again with today's code digests, fingerprint and
upstream fingerprints, its models under the names today's code gives them (the same
files, copied; a name no record lists any more is removed) and a ``requalified``
entry: from which commit and fingerprint, by which commit, on which paths, what was
replayed. A difference leaves the run to do and names it (the goal or update, the
value recorded, the value now); ``plan`` says so. A run that ends before its goals
because it trains a learner that is not kept (``train.ReplayEnd``) is requalified on
its learners alone. The tables are not requalified: they are cheap to make again.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from mbold.core import cache
from mbold.study import provenance
from mbold.study.execution import _papermill
from mbold.study.manifest import NOTEBOOK, at
from mbold.study.presets import Run, StudyError
from mbold.study.records import Records, read_json
from mbold.study.verify import ROUNDING, path_of, rounding

GOALS, ROWS = 2, 2  # what a requalification replays by default: the reliability page says why
CODE_CHANGED = "code changed"


def candidates(study, runs: list[Run], state: dict) -> list[Run]:
    """The runs of ``runs`` whose record differs from today's run in code alone."""
    return [r for r in runs if r.task is not None and state[r.stem].startswith(CODE_CHANGED)]


def owners(study, runs: list[Run]) -> dict[str, str]:
    """Each model the records list (by its SHA-256) -> the run that made it: the first in
    execution order whose record lists it."""
    out: dict[str, str] = {}
    for run in runs:
        for m in (study.records.record(run) or {}).get("models") or []:
            out.setdefault(m["sha256"], run.stem)
    return out


class Ledger:
    """What was replayed of one run for today's fingerprint: ``results/<preset>/requalify/<run>.json``."""

    def __init__(self, results: Path, run: Run, fingerprint: str):
        self.path = Path(results) / run.preset / "requalify" / f"{run.stem}.json"
        seen = read_json(self.path) or {}
        self.fingerprint = fingerprint
        self.items: dict = seen.get("items", {}) if seen.get("fingerprint") == fingerprint else {}
        self.renamed: dict = seen.get("renamed", {}) if seen.get("fingerprint") == fingerprint else {}

    def note(self, item: str, ok: bool, path: str, said: str = "") -> None:
        """``item`` compared on ``path``: a match stays a match; a difference is kept
        until a match (another path's) replaces it."""
        if not (self.items.get(item) or {}).get("ok"):
            self.items[item] = {"ok": ok, "path": path, **({"said": said} if said else {})}

    def save(self) -> None:
        cache.atomic_write_json(self.path, {"fingerprint": self.fingerprint, "items": self.items,
                                            "renamed": self.renamed})

    def refused(self) -> str:
        """The first difference kept, in words, or ""."""
        return next((f"{k}: {v['said']}" for k, v in sorted(self.items.items()) if not v["ok"]), "")


def refusal(results: Path, run: Run) -> str:
    """What a requalification of ``run`` found different for today's fingerprint, or ""."""
    return Ledger(results, run, run.fingerprint()).refused()


def requalify(study, preset: str, goals: int = GOALS, rows: int = ROWS, notebooks=None, tasks=None, seeds=None,
              seconds: float | None = None, out=print) -> dict[str, str]:
    """Every run of the selection whose code alone changed, replayed and, where all is
    equal, sealed again (module docstring): run -> what became of it."""
    from mbold.study.machine import label, machine

    for name, value in (("goals", goals), ("rows", rows)):
        if type(value) is not int or value < 1:
            raise StudyError(f"requalify: --{name} must be a positive number, got {value!r}")
    deadline = time.time() + seconds if seconds is not None else None
    every = study.plan(preset)
    chosen = {r.stem for r in study.plan(preset, notebooks, tasks, seeds)}
    state, made = study.status(every), owners(study, every)
    todo = [r for r in candidates(study, every, state) if r.stem in chosen]
    if not todo:
        out(f"preset {preset}: no run whose code alone changed" + (" in the selection" if chosen else ""))
        return {}
    here = label(machine())
    out(f"preset {preset}: {len(todo)} runs whose code alone changed; replaying {goals} goals of each evaluation "
        f"and {rows} log rows of each learner they made, on {here.rsplit(',', 1)[0]}, with the threads each "
        f"record names)")
    said, longest = {}, 0.0
    for run in todo:
        if deadline is not None and time.time() + longest > deadline:
            said[run.stem] = "left: the time bound"
            out(f"left  {run.stem}: not started, the time bound")
            continue
        t0 = time.time()
        try:
            said[run.stem] = _one(study, run, every, made, goals, rows, out)
        except Exception as e:  # noqa: BLE001  (the notebook's own error, said; the other runs go on)
            said[run.stem] = f"failed: {getattr(e, 'ename', type(e).__name__)}: {getattr(e, 'evalue', e)}"
            out(f"FAIL  {run.stem}: {said[run.stem][len('failed: '):]}")
        longest = max(longest, time.time() - t0)
    _prune(study.results / preset)
    return said


def _one(study, run: Run, every: list[Run], made: dict, goals: int, rows: int, out) -> str:
    from mbold.study.machine import label, machine

    rec = study.records.record(run)
    fingerprint, here = run.fingerprint(), label({**machine(), "torch_threads": _threads(rec)})
    ledger = Ledger(study.results, run, fingerprint)
    need = _goal_items(run, rec, goals)
    mine = {m["sha256"]: m["path"] for m in rec.get("models") or [] if made.get(m["sha256"]) == run.stem}
    if not ledger.items.get("ended") and not any(path_of(p) == path_of(here) for p in need.values()) and not mine:
        paths = sorted({path_of(p) or "a path not named" for p in need.values()})
        out(f"wait  {run.stem}: its goals were played on {'; '.join(paths)}, not here ({path_of(here)})")
        return f"needs {'; '.join(paths)}"
    t0 = time.time()
    played, entries, ended = _replay(study, run, rec, list(mine), goals, rows)
    for item, (recorded, now) in _goal_pairs(run, rec, played, goals).items():
        if path_of(need[item]) == path_of(here):
            d = rounding(recorded, now)
            ledger.note(item, d is not None, path_of(here), "" if d is not None else _first(recorded, now))
    for e in entries:
        if e.get("sha256") and e.get("today"):
            ledger.renamed[e["sha256"]] = e["today"]
        if "played" in e:
            item, said = _learner(e, rec)
            ledger.note(item, not said, path_of(here), said)
    if ended:
        ledger.items["ended"] = {"ok": True, "path": path_of(here), "said": "a learner that is not kept"}
    ledger.save()
    required = {f"learner {m}" for m in mine.values()} | {k for k in ledger.items if k.startswith("learner ")} | (
        {"ended"} if ledger.items.get("ended") else set(need))
    missing = sorted(k for k in required if k not in ledger.items)
    took = time.time() - t0
    if ledger.refused():
        out(f"DIFF  {run.stem}: {ledger.refused()} ({took:.0f} s)")
        return f"refused: {ledger.refused()}"
    if missing:
        paths = sorted({path_of(need[k]) for k in missing if k in need})
        out(f"part  {run.stem}: {len(required) - len(missing)} of {len(required)} items equal here; the others "
            f"were played on {'; '.join(paths)} ({took:.0f} s)")
        return f"needs {'; '.join(paths)}"
    _seal(study, run, rec, every, ledger, goals, rows, required)
    out(f"ok    {run.stem}: {len(required)} items replayed equal; sealed again with today's code ({took:.0f} s)")
    return "requalified"


def _threads(rec: dict) -> int:
    return int((rec.get("machine") or {}).get("torch_threads") or 1)


def _goal_items(run: Run, rec: dict, goals: int) -> dict[str, str]:
    """Each goal row the replay compares, ``<outcome> goal <i>`` -> the path it was played on."""
    out = {}
    for path, _ in NOTEBOOK[run.notebook].outcomes.values():
        found = at(rec, path)
        for row in (found or {}).get("per_goal", [])[:goals]:
            out[f"{path or 'record'} goal {row['goal']}"] = row.get("machine", "")
    return out


def _goal_pairs(run: Run, rec: dict, played: dict | None, goals: int) -> dict:
    out = {}
    for path, _ in NOTEBOOK[run.notebook].outcomes.values():
        recorded, now = (at(rec, path) or {}).get("per_goal", [])[:goals], (at(played or {}, path) or {})
        for r, p in zip(recorded, now.get("per_goal", [])):
            out[f"{path or 'record'} goal {r['goal']}"] = (r, p)
    return out


def _first(recorded: dict, now: dict) -> str:
    keys = sorted((recorded.keys() | now.keys()) - {"machine"})
    return ", ".join(f"{k} {recorded.get(k)!r} recorded, {now.get(k)!r} now" for k in keys
                     if recorded.get(k) != now.get(k))


def _learner(entry: dict, rec: dict) -> tuple[str, str]:
    """(the learner's item, "" or its first difference): its replayed rows against the
    rows kept beside its model, or against a learning curve of ``rec``."""
    played = entry["played"]
    if entry.get("sha256"):
        listed = [m["path"] for m in rec.get("models") or [] if m["sha256"] == entry["sha256"]]
        item = f"learner {listed[0] if listed else entry['today']}"
        for kept, now in zip(entry["kept"], played):
            for k, v in kept.items():
                if v is not None and not _close(v, now.get(k)):
                    return item, f"update {kept.get('update')}: {k} {v!r} kept, {now.get(k)!r} now"
        return item, "" if len(entry["kept"]) == len(played) else f"{len(entry['kept'])} rows kept, {len(played)} now"
    item = f"learner {entry['learner']}"
    for curve in _curves(rec):
        ups, metric = curve["update"][:len(played)], curve["metric"]
        if ups == [r["update"] for r in played] and all(metric in r for r in played):
            diff = [(u, v, r[metric]) for u, v, r in zip(ups, curve["value"], played) if not _close(v, r[metric])]
            return item, "" if not diff else f"update {diff[0][0]}: {metric} {diff[0][1]!r} recorded, {diff[0][2]!r} now"
    return item, f"no learning curve of the record has its first {len(played)} rows"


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


def _replay(study, run: Run, rec: dict, mine: list, goals: int, rows: int):
    """The run's notebook executed again in a replay: (its record or None, what its
    learners replayed, whether it ended at a learner that is not kept)."""
    preset = run.preset
    with tempfile.TemporaryDirectory(prefix=f"requalify-{run.stem}-") as tmp:
        base = Path(tmp) / "results" / preset
        shutil.copytree(study.results / preset / "records", base / "records")
        (base / "models").parent.mkdir(parents=True, exist_ok=True)
        if (study.results / preset / "models").exists():
            (base / "models").symlink_to((study.results / preset / "models").resolve(), target_is_directory=True)
        records = Records(Path(tmp) / "results", study.root)
        nb_path, _ = records.paths(run)
        rec_path = base / "records" / f".{run.stem}.replay.json"
        out_path = Path(tmp) / "replay.jsonl"
        out_path.touch()
        replay = {"goals": goals, "rows": rows, "learners": mine, "code": rec.get("code") or {}, "out": str(out_path)}
        params = {**run.params, "preset": preset, "results_dir": base, "record_path": rec_path,
                  "task": run.task, "seed": run.seed}
        ended = False
        with _env(MBOLD_REPLAY=json.dumps(replay), OMP_NUM_THREADS=str(_threads(rec))):
            try:
                played, _ = _papermill(run.notebook, run.source.read_text(), params, nb_path, rec_path, records,
                                       progress=False)
            except Exception as e:
                if getattr(e, "ename", None) != "ReplayEnd":
                    raise
                played, ended = None, True
        entries = [json.loads(line) for line in out_path.read_text().splitlines() if line.strip()]
    return played, entries, ended


@contextlib.contextmanager
def _env(**values):
    before = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _seal(study, run: Run, rec: dict, every: list[Run], ledger: Ledger, goals: int, rows: int, items) -> None:
    """The record of ``run`` sealed again with today's code, its models under today's names."""
    base = study.results / run.preset
    models = [{**m, "path": ledger.renamed.get(m["sha256"], m["path"])} for m in rec.get("models") or []]
    for was, m in zip(rec.get("models") or [], models):
        for a, b in ((base / was["path"], base / m["path"]), ((base / was["path"]).with_suffix(".json"),
                                                               (base / m["path"]).with_suffix(".json"))):
            if not b.exists():
                cache.atomic_write_bytes(b, a.read_bytes())
    for m in models:  # the files the record will list are the models it lists now
        if not (base / m["path"]).exists() or cache.checksum(base / m["path"]) != m["sha256"]:
            raise StudyError(f"{run.stem}: {base / m['path']} is not the model its record lists (SHA-256 "
                             f"{m['sha256'][:12]}); not sealed again")
    ups = study.upstream(run, every)
    entry = {"at": time.strftime("%Y-%m-%dT%H:%M:%S"), "commit": provenance.commit(study.root),
             "from_commit": rec.get("commit"), "fingerprint_was": rec.get("fingerprint"),
             "code_changed": provenance.changed(run.code(), rec.get("code")),
             "paths": sorted({v["path"] for v in ledger.items.values()}),
             "renamed": {was["path"]: m["path"] for was, m in zip(rec.get("models") or [], models)
                         if was["path"] != m["path"]},
             "replayed": {"goals_each": goals, "rows_each": rows, "items": sorted(items)}}
    new = {**rec, "code": run.code(), "fingerprint": run.fingerprint(),
           "upstream": {u.stem: (study.records.record(u) or {}).get("fingerprint") for u in ups},
           "models": models,
           "requalified": [*(rec.get("requalified") or []), entry]}
    new.pop("seal", None)
    new["seal"] = provenance.seal(new)
    cache.atomic_write_json(study.records.paths(run)[1], new)
    ledger.path.unlink(missing_ok=True)


def _prune(base: Path) -> None:
    """Each model a requalification renamed that no record of ``base`` lists any more, removed."""
    listed = {m["path"] for p in (base / "records").glob("*.json") for m in (read_json(p) or {}).get("models") or []}
    renamed = set()
    for p in (base / "records").glob("*.json"):
        for q in (read_json(p) or {}).get("requalified") or []:
            renamed |= set(q.get("renamed") or {})
    for old in renamed - listed:
        for f in (base / old, (base / old).with_suffix(".json")):
            f.unlink(missing_ok=True)
