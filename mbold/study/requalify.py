"""Requalification: a run whose library code alone changed since its record ran is
checked by replay with today's code instead of being run again.

    python -m mbold requalify --preset cpu [--goals 2] [--rows 2] [--notebook NAME ...]
                              [--tasks T ...] [--seeds S ...] [--results DIR] [--for 1h]

``plan`` lists such a run as ``requalify`` (its parameters, notebook source and the
records it reads are those of its record; only digests of ``mbold`` modules differ).
For each, in execution order, its notebook is executed again with today's code in a
replay (``mbold.study.replay``): every evaluation plays its first ``goals`` goals alone,
and every learner whose model the run made (the first run in execution order whose
record lists its SHA-256), or that keeps no model (Dreamer), is trained again from its
seed for its first ``rows`` rows of training log (a model the run kept along such a learner's
training, ``keep_at``, is checked by its kept log's first rows against the same rows). Then

- each evaluation's rows (the ``outcomes`` of its notebook's manifest) are compared
  with the record's first ``goals``, on this machine's compute path only, exactly or
  to ``replay.ROUNDING``;
- each learner's rows with the rows of the log kept beside its model, or, where it
  keeps none, with the learning curve of the record that holds them, wherever its
  first rows were trained (the records do not say).

What was compared is kept in ``results/<preset>/requalify/<run>.json`` for today's
fingerprint, so that a run whose goals were played on two compute paths is
requalified over two machines (``MBOLD_FLOAT32_AVX2=1`` makes a CPU with native
bfloat16 compute the float32/AVX2 path). Once every item of a run is replayed and
equal, its record is sealed again with today's code digests, fingerprint and
upstream fingerprints, its models named as today's code names them (an alias beside
each file, ``mbold.learning.store.alias``: the bytes are not copied; an alias no record
names any more is removed) and a ``requalified``
entry: from which commit and fingerprint, by which commit, on which paths, what was
replayed, and the seconds and machine of the replay that sealed it. A difference leaves the run to do and names it (the goal or update, the
value recorded, the value now); ``plan`` says so. A run that ends before its goals
because it trains a learner that is not kept (``train.ReplayEnd``) is requalified on
its learners alone. The tables are not requalified: they are cheap to make again.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd

from mbold.core import cache
from mbold.learning import store
from mbold.study import budget, provenance
from mbold.study.machine import label, machine, path_of
from mbold.study.presets import Run, StudyError, ref
from mbold.study.records import read_json
from mbold.study.replay import difference, evaluations, learner_difference, played_again, rounding, threads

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
        ours = seen if seen.get("fingerprint") == fingerprint else {}
        self.items: dict = ours.get("items", {})
        self.renamed: dict = ours.get("renamed", {})
        self.refused: str = ours.get("refused", "")  # what the last replay of today's code found different

    def note(self, item: str, ok: bool, path: str, said: str = "") -> None:
        """``item`` compared on ``path``: a match stays a match; a difference is kept, with
        the paths tried, until a match (another path's) replaces it."""
        seen = self.items.get(item) or {}
        if not seen.get("ok"):
            tried = sorted({*seen.get("tried", [seen["path"]] if seen else []), path})
            self.items[item] = {"ok": ok, "path": path, "tried": tried, **({"said": said} if said else {})}

    def save(self, refused: str = "") -> None:
        cache.atomic_write_json(self.path, {"fingerprint": self.fingerprint, "items": self.items,
                                            "renamed": self.renamed, **({"refused": refused} if refused else {})})

    def differs(self, item: str, paths: set) -> str:
        """``item``'s difference in words once it was tried on every path of ``paths`` and
        matched on none, else ""."""
        seen = self.items.get(item) or {}
        done = not seen.get("ok") and seen and paths <= set(seen.get("tried", [seen.get("path")]))
        return f"{item}: {seen.get('said', '')}" if done else ""


def refusal(results: Path, run: Run) -> str:
    """What a requalification of ``run`` found different for today's fingerprint, or ""."""
    return Ledger(results, run, run.fingerprint()).refused


def requalify(study, preset: str, goals: int = GOALS, rows: int = ROWS, notebooks=None, tasks=None, seeds=None,
              seconds: float | None = None, out=print) -> dict[str, str]:
    """Every run of the selection whose code alone changed, replayed and, where all is
    equal, sealed again (module docstring): run -> what became of it."""
    for name, value in (("goals", goals), ("rows", rows)):
        if type(value) is not int or value < 1:
            raise StudyError(f"requalify: --{name} must be a positive number, got {value!r}")
    deadline = time.time() + seconds if seconds is not None else None
    every = study.plan(preset)
    chosen = {r.stem for r in study.plan(preset, notebooks, tasks, seeds)}
    selected = bool(notebooks or tasks or seeds is not None)
    state, made = study.status(every), owners(study, every)
    todo = [r for r in candidates(study, every, state) if r.stem in chosen]
    if not todo:
        out(f"preset {preset}: no run whose code alone changed" + (" in the selection" if selected else ""))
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
            why = f"{getattr(e, 'ename', type(e).__name__)}: {getattr(e, 'evalue', e)}"
            said[run.stem] = f"failed: {why}"
            Ledger(study.results, run, run.fingerprint()).save(refused=f"the replay failed: {why}")
            out(f"FAIL  {run.stem}: {why}")
        longest = max(longest, time.time() - t0)
    _prune(study.results / preset)
    return said


def needs(run: Run, rec: dict, made: dict, goals: int) -> tuple[dict, set, dict]:
    """Where a replay of ``run`` (its record ``rec``; ``made``: ``owners``) compares: each of its
    evaluations' first ``goals`` goals -> the compute path it was played on; the paths its
    learners' first rows may have been trained on (the record's, or one its goals were played
    on: the records do not say); and the models it made (SHA-256 -> path)."""
    need = {f"{e.evaluation} goal {r['goal']}": path_of(r.get("machine", ""))
            for e in evaluations(run, rec, None, goals, "") for r in e.recorded}
    mine = {m["sha256"]: m["path"] for m in rec.get("models") or [] if made.get(m["sha256"]) == run.stem}
    trained_on = {path_of(label(rec["machine"])) if rec.get("machine") else "", *need.values()} - {""}
    return need, trained_on, mine


def starts_on(need: dict, trained_on: set, mine: dict) -> list[str]:
    """The compute paths a replay of the run (``needs``) can start on: its goals' paths, or, where it
    made models, the paths they may have been trained on."""
    return sorted(set(need.values()) if not mine else trained_on) or ["a path not named"]


def outlook(study, runs: list[Run], every: list[Run], goals: int = GOALS) -> list[str]:
    """What requalifying ``runs`` (of ``every``, their preset's plan) takes, in lines for ``plan``:
    per compute path their replays start on, the runs and their seconds one after the other at
    each record's last requalification, and the datasets this machine's cache lacks that the
    replays read, collected first by the first replay that reads each (``budget.collections``,
    with the threads its record names as workers)."""
    made, here, rows = owners(study, every), machine(), {}
    recs = {run.stem: study.records.record(run) or {} for run in runs}
    for run in runs:
        rec = recs[run.stem]
        where = "; ".join(starts_on(*needs(run, rec, made, goals)))
        seconds = (rec.get("requalified") or [{}])[-1].get("seconds")
        row = rows.setdefault(where, {"runs": 0, "s": 0.0, "unknown": 0})
        row["runs"] += 1
        if isinstance(seconds, (int, float)):
            row["s"] += seconds
        else:
            row["unknown"] += 1
    native = path_of(label({**here, "torch_threads": 1})).split(", ")[1:3]  # this machine's kernels and precision

    def named(path: str) -> str:
        kind = path.split(", ")[1:3]
        return path + (" (this machine's)" if kind == native else " (this machine's with MBOLD_FLOAT32_AVX2=1)"
                       if kind == ["AVX2", "float32"] and here.get("native_bfloat16") else "")

    lines = ["requalifying them replays, one after the other, at each record's last requalification:"]
    for where, row in sorted(rows.items()):
        paths = where.split("; ")
        lines.append(f"  on {named(paths[0]) if len(paths) == 1 else 'each of ' + ' and '.join(map(named, paths))}: "
                     f"{row['runs']} runs, {row['s'] / 60:.0f} min"
                     + (f" ({row['unknown']} not replayed before)" if row["unknown"] else ""))
    missing = budget.collections(study, runs, lambda run: threads(recs[run.stem]), missing_only=True)
    if missing:
        lines += [f"the replays read {len(missing)} dataset(s) this machine's cache ({cache.root()}) lacks, each "
                  f"collected by the first replay that reads it:", *missing]
    return lines


def _one(study, run: Run, every: list[Run], made: dict, goals: int, rows: int, out) -> str:
    rec = study.records.record(run)
    fingerprint, here = run.fingerprint(), path_of(label({**machine(), "torch_threads": threads(rec)}))
    ledger = Ledger(study.results, run, fingerprint)
    need, trained_on, mine = needs(run, rec, made, goals)
    paths = starts_on(need, trained_on, mine)
    if here not in paths:
        out(f"wait  {run.stem}: its goals and models were made on {'; '.join(paths)}, not here ({here})")
        return f"needs {'; '.join(paths)}"
    fresh, t0 = budget.missing_datasets([run]), time.time()  # a dataset the replay collects first
    played, entries, ended = played_again(study, run, rec, list(mine), goals, rows)
    for e in evaluations(run, rec, played, goals, here):
        for recorded, now in zip(e.recorded, e.played):
            if path_of(recorded.get("machine", "")) == here:
                d = rounding(recorded, now)
                ledger.note(f"{e.evaluation} goal {recorded['goal']}", d is not None, here,
                            "" if d is not None else difference(recorded, now))
    for e in entries:
        if e.get("sha256") and e.get("today"):
            ledger.renamed[e["sha256"]] = e["today"]
        if "played" in e:
            item, said = learner_difference(e, rec)
            ledger.note(item, not said, here, said)
    for item, said in along_training(study.results / run.preset, mine, entries, rec):
        ledger.note(item, not said, here, said)
    if ended:
        ledger.items["ended"] = {"ok": True, "path": here, "said": "a learner that is not kept"}
    required = {f"learner {m}" for m in mine.values()} | {k for k in ledger.items if k.startswith("learner ")} | (
        {"ended"} if ledger.items.get("ended") else set(need))
    refused = next((d for k in sorted(required) if (d := ledger.differs(k, {need[k]} if k in need else trained_on))),
                   "")
    ledger.save(refused)
    left = sorted(k for k in required if not (ledger.items.get(k) or {}).get("ok"))
    # the collection's wall time here: from the replay's start to the dataset's completion (its shards may have
    # been begun by an earlier, interrupted process, which its meta's ``collect_seconds`` would count)
    collected = max(((f / "meta.json").stat().st_mtime - t0 for f in fresh.values() if (f / "meta.json").exists()),
                    default=0.0)
    took = time.time() - t0 - collected
    if refused:
        out(f"DIFF  {run.stem}: {refused} ({took:.0f} s)")
        return f"refused: {refused}"
    if left:
        paths = sorted(set().union(*(({need[k]} if k in need else trained_on)
                                     - set((ledger.items.get(k) or {}).get("tried", ())) for k in left)))
        out(f"part  {run.stem}: {len(required) - len(left)} of {len(required)} items equal here; the others wait "
            f"for {'; '.join(paths)} ({took:.0f} s)")
        return f"needs {'; '.join(paths)}"
    _seal(study, run, rec, every, ledger, goals, rows, required,
          {"seconds": round(took, 1), "machine": label({**machine(), "torch_threads": threads(rec)}),
           **({"collected_seconds": round(collected, 1)} if collected else {})})
    out(f"ok    {run.stem}: {len(required)} items replayed equal; sealed again with today's code ({took:.0f} s"
        + (f", after {collected:.0f} s collecting its dataset" if collected else "") + ")")
    return "requalified"


def along_training(base: Path, mine: dict, entries: list, rec: dict) -> list[tuple[str, str]]:
    """Each model the run made that its replay did not read, kept along the training of a
    learner it replayed (``keep_at``: the same learner, by its sidecar, at an earlier update):
    (its item, "" or its first difference): its kept log's first rows against that learner's
    rows played again (``learner_difference``)."""
    replayed = {e["learner"]: e for e in entries if "played" in e and e.get("sha256")}
    read = {e.get("sha256") for e in entries}
    out = []
    for sha, path in mine.items():
        side = read_json((base / path).with_suffix(".json")) or {}
        e = replayed.get(side.get("learner"))
        log = side.get("log") or {}
        if sha in read or e is None or not log.get("columns"):
            continue
        rows = pd.DataFrame(dict(zip(log["columns"], log["values"]))).head(len(e["played"]))
        kept = json.loads(rows.drop(columns="seconds").to_json(orient="records"))  # as the replay writes its rows
        out.append(learner_difference({**e, "sha256": sha, "kept": kept}, rec))
    return out


def _seal(study, run: Run, rec: dict, every: list[Run], ledger: Ledger, goals: int, rows: int, items,
          cost: dict) -> None:
    """The record of ``run`` sealed again with today's code, its models named as today's code names them;
    ``cost``: the replay's seconds and the machine it ran on, kept in the ``requalified`` entry (the
    seconds of a dataset the replay collected first apart, as ``collected_seconds``)."""
    base = study.results / run.preset
    models = rec.get("models") or []
    for m in models:  # the files the record lists are the models it lists
        if not (base / m["path"]).exists() or cache.checksum(base / m["path"]) != m["sha256"]:
            raise StudyError(f"{run.stem}: {base / m['path']} is not the model its record lists (SHA-256 "
                             f"{m['sha256'][:12]}); not sealed again")
    named = {m["path"]: ledger.renamed[m["sha256"]] for m in models
             if ledger.renamed.get(m["sha256"], m["path"]) != m["path"]}
    for kept, today in named.items():
        store.alias(base / today, base / kept, next(m["sha256"] for m in models if m["path"] == kept))
    ups, code = [*study.upstream(run, every), *study.parameters.base_upstream(run)], run.code()
    entry = {"at": time.strftime("%Y-%m-%dT%H:%M:%S"), "commit": provenance.commit(study.root),
             "from_commit": rec.get("commit"), "fingerprint_was": rec.get("fingerprint"),
             "code_changed": provenance.changed(code, rec.get("code")),
             "paths": sorted({v["path"] for v in ledger.items.values()}),
             "named": named,
             "replayed": {"goals_each": goals, "rows_each": rows, "items": sorted(items)}, **cost}
    new = {**rec, "code": code, "fingerprint": run.fingerprint(),
           "upstream": {ref(u, run.preset): (study.records.record(u) or {}).get("fingerprint") for u in ups},
           "requalified": [*(rec.get("requalified") or []), entry]}
    new.pop("seal", None)
    new["seal"] = provenance.seal(new)
    cache.atomic_write_json(study.records.paths(run)[1], new)
    ledger.path.unlink(missing_ok=True)


def _prune(base: Path) -> None:
    """Each alias of ``base``'s models that no record's last requalification names, removed; and
    each model an older requalification copied to a new name that no record lists any more."""
    listed, named, renamed = set(), set(), set()
    for rec in (read_json(p) or {} for p in (base / "records").glob("*.json")):
        listed |= {m["path"] for m in rec.get("models") or []}
        last = (rec.get("requalified") or [{}])[-1]
        named |= {str(Path(today).with_suffix(".alias")) for today in (last.get("named") or {}).values()}
        renamed |= {old for q in rec.get("requalified") or [] for old in q.get("renamed") or {}}
    for link in (base / "models").glob("*/*.alias"):
        if str(link.relative_to(base)) not in named:
            link.unlink(missing_ok=True)
    for old in renamed - listed:
        for f in (base / old, (base / old).with_suffix(".json")):
            f.unlink(missing_ok=True)
