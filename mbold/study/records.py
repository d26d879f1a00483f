"""The runner's view of a results folder: where each run's executed notebook and record
go, whether each run is up to date and why not, how long runs took, and the log of
the runner's invocations (``runner.json``).

A run is up to date when its record is sealed and unchanged (``mbold.study.provenance``),
holds the fingerprint the run has today (its parameters, notebook source and the
code of the ``mbold`` modules it runs) and the fingerprints of the runs it reads
(or one they were requalified from, ``fingerprints``), and those are up to date in
turn. A run whose code alone changed is ``code changed: <modules>``: a requalification
(``mbold.study.requalify``) can seal it again without running it.

What the notebooks write: a notebook run writes one JSON record (``write_record``) with its metrics; the
runner adds what identifies the run (notebook, task, seed, parameters, wall time)
and seals it. Reading a record whose seal no longer matches is an error.
Figures go to ``results/<preset>/figures/<notebook>-<task>-s<seed>-<name>.png``.
What an unfinished run has done so far (``mbold.evaluate``'s kept goals) goes to
``results/<preset>/progress/<stem>/`` until its record lands (``progress_dir``).
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from mbold.core import cache
from mbold.study import provenance, schema
from mbold.study.presets import Presets, Run, ref, stem


class Records:
    """The records of the results folder ``results`` (``root``: the checkout, whose
    own committed records give earlier wall times when ``results`` is elsewhere)."""

    def __init__(self, results: Path, root: Path):
        self.results, self.root = Path(results), Path(root)

    def paths(self, run: Run) -> tuple[Path, Path]:
        base = self.results / run.preset
        return base / "notebooks" / f"{run.stem}.ipynb", base / "records" / f"{run.stem}.json"

    def record(self, run: Run) -> dict | None:
        return read_json(self.paths(run)[1])

    def status(self, runs: list[Run]) -> dict[str, str]:
        """For every run of ``runs`` (a whole preset's plan, so that dependencies are
        known): "" when up to date, else why it is not. A run that reads the base preset's
        records (``Presets.base_upstream``) answers to that preset's status too."""
        out: dict[str, str] = {}
        presets, bases = Presets(self.root), {}
        for run in runs:  # in execution order: a run's dependencies come first
            rec = self.record(run)
            if rec is None or not self.paths(run)[0].exists():
                out[run.stem] = "no record"
            elif provenance.sealed(rec) is None:
                out[run.stem] = "the record has no seal: written before records were sealed"
            elif not provenance.sealed(rec):
                out[run.stem] = "the record was changed after its run wrote it"
            elif of(rec) != run.stem:
                out[run.stem] = f"the record is {of(rec)}'s, not this run's"
            elif rec.get("fingerprint") != run.fingerprint():
                modules = provenance.changed(run.code(), rec.get("code"))
                out[run.stem] = ("parameters or notebook changed" if rec.get("inputs") != run.inputs() else
                                 f"code changed: {', '.join(modules)}" if modules else "code changed")
            else:
                seen = rec.get("upstream") or {}
                ups = [(u.stem, u, out.get(u.stem, "")) for u in Presets.upstream(run, runs)]
                for u in presets.base_upstream(run):  # named by their preset too, their status that preset's
                    if u.preset not in bases:
                        bases[u.preset] = self.status(presets.whole_plan(u.preset))
                    ups.append((ref(u, run.preset), u, bases[u.preset][u.stem]))
                stale = [name for name, _, why in ups if why]
                changed = [name for name, u, why in ups if not why
                           and seen.get(name) not in fingerprints(self.record(u) or {})]
                # the same fingerprint, run again after this run began: its content may differ
                # (its own upstream changed), and this run read the earlier one
                began = rec.get("started") or rec.get("finished") or ""
                again = [name for name, u, why in ups if not why and name not in changed
                         and (self.record(u) or {}).get("finished", "") > began]
                out[run.stem] = (f"depends on {', '.join(stale)}, not up to date" if stale else
                                 f"{', '.join(changed)} changed since it ran" if changed else
                                 f"{', '.join(again)} ran again since it ran" if again else "")
        return out

    def kept(self, run: Run) -> str:
        """What a stopped run of ``run`` has kept to resume from (``mbold.study.execution``),
        in words: each evaluation's finished goals and the machines they were played on;
        "" when nothing is kept."""
        entries = kept_goals(progress_dir(self.results / run.preset, run.stem))
        if not entries:
            return ""
        machines = sorted({played_by(e) for es in entries.values() for e in es})
        return ", ".join(f"{k} {len(e)} goals" for k, e in entries.items()) + f" played on {'; '.join(machines)}"

    def earlier(self, run: Run, any_seed: bool = False):
        """The records of ``run`` there are, up to date or not: this folder's, then the
        checkout's own (the committed results) when this folder is elsewhere, then,
        with ``any_seed``, the checkout's records of the same notebook and task in any
        preset and seed."""
        own = self.paths(run)[1]
        paths = [own, self.root / "results" / own.relative_to(self.results)]
        if any_seed:
            paths += sorted((self.root / "results").glob(f"*/records/{run.notebook}-{run.task}-s*.json"))
        for path in paths:
            rec = read_json(path)
            if isinstance(rec, dict):
                yield rec



VERIFIED = "verified.json"  # in results/<preset>/: what `verify` found, by run (mbold.study.verify)


def verified(results: Path) -> dict:
    """The verify report of a preset's ``results`` folder (``VERIFIED``), by run; {} without one."""
    found = read_json(Path(results) / VERIFIED)
    return found.get("runs", {}) if isinstance(found, dict) else {}


def unverified(results: Path, stems: list[str]) -> list[str]:
    """Of the runs ``stems`` with a record in ``results``, those the verify report does not
    vouch for: never verified, verified as a record other than today's, or found to differ."""
    seen, out = verified(results), []
    for name in stems:
        rec = read_json(Path(results) / "records" / f"{name}.json")
        if isinstance(rec, dict):
            entry = seen.get(name) or {}
            if entry.get("seal") != rec.get("seal") or not entry.get("ok"):
                out.append(name)
    return out


def fingerprints(record: dict) -> set:
    """The fingerprints a record answers to: its own and, where it was requalified
    (``mbold.study.requalify``), those of the code it was first made with."""
    return {record.get("fingerprint"), *(q.get("fingerprint_was") for q in record.get("requalified") or [])}


def read_json(path: Path):
    """The JSON in ``path``, or None when there is none or it cannot be read."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


class RunnerLog:
    """``results/<preset>/runner.json``: each invocation of the runner, its number of
    parallel jobs, when it started, how long it has been running (updated every
    minute and after each run, so an interrupted invocation keeps its time) and the
    runs it finished. A study resumed over several invocations took the sum. The
    invocation is on file from the start, so that a notebook it runs (the tables)
    counts it."""

    def __init__(self, path: Path, jobs: int):
        self.path = path
        self.data = self.load(path)
        self.t0 = time.time()
        self.entry = {"started": time.strftime("%Y-%m-%dT%H:%M:%S"), "jobs": jobs, "cores": os.cpu_count(),
                      "seconds": 0.0, "runs": {}}
        self.data["invocations"].append(self.entry)
        self.beat()

    @staticmethod
    def load(path: Path) -> dict:
        """The log at ``path`` (none yet: no invocations); one that cannot be read is
        moved aside (``cache.move_aside``) with a warning, never silently replaced."""
        if not path.exists():
            return {"invocations": []}
        try:
            data = json.loads(path.read_text())
            if not isinstance(data, dict) or not isinstance(data.get("invocations"), list):
                raise ValueError("no list of invocations")
            return data
        except (OSError, ValueError) as e:
            moved = cache.move_aside(path)
            print(f"warning: {path} cannot be read ({e}); moved to {moved}, and the study's time on record "
                  f"starts again from this invocation", file=sys.stderr, flush=True)
            return {"invocations": []}

    def beat(self) -> None:
        self.entry["seconds"] = time.time() - self.t0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        cache.atomic_write_json(self.path, self.data)

    def done(self, stem: str, seconds: float) -> None:
        self.entry["runs"][stem] = round(seconds, 1)
        self.beat()


def write_record(path, **metrics) -> dict:
    cache.atomic_write_json(Path(path), metrics)
    return metrics


def kept_goals(folder: Path) -> dict[str, list]:
    """The finished goals a run's progress ``folder`` keeps, by evaluation (those with any)."""
    entries = {p.name.split(".")[0]: (read_json(p) or {}).get("entries", ()) for p in sorted(folder.glob("*.json"))
               if p.name != "key.json"}
    return {k: list(e) for k, e in entries.items() if e}


def played_by(entry: dict) -> str:
    """The machine and compute path a kept goal's row names."""
    return entry.get("row", {}).get("machine", "an unnamed machine")


def progress_dir(results_dir, stem: str) -> Path:
    """Where the run ``stem`` keeps its finished goals while it runs: the runner
    clears it when the run's fingerprint, its upstream or the machine's kind changes,
    and removes it once the record lands (``mbold.study.execution``)."""
    return Path(results_dir) / "progress" / stem


def read_records(results_dir, notebook: str | None = None) -> list[dict]:
    folder = Path(results_dir) / "records"
    recs = [_checked(p) for p in sorted(folder.glob("*.json")) if not p.name.startswith(".")]
    return [r for r in recs if notebook is None or r.get("notebook") == notebook]


def _checked(path: Path) -> dict:
    """The record at ``path``; an error naming it when it was changed after its run
    wrote it (its seal no longer matches: ``mbold.study.provenance``), or when it is
    not a record (not JSON, not a mapping)."""
    try:
        record = json.loads(path.read_text())
    except ValueError as e:
        raise ValueError(f"{path}: not a record ({e}); a file in records/ is a run's record: move it out, or "
                         f"run again the run it was (python -m mbold plan names it)") from e
    if not isinstance(record, dict):
        raise ValueError(f"{path}: not a record (a {type(record).__name__}, not a mapping); move it out of records/")
    if provenance.sealed(record) is False:
        raise ValueError(f"{path}: the record was changed after its run wrote it (its seal does not match); "
                         f"run it again (python -m mbold plan names it)")
    if record.get("notebook") is not None and of(record) != path.stem:
        raise ValueError(f"{path}: the record is {of(record)}'s, not {path.stem}'s; run {path.stem} again "
                         f"(python -m mbold plan names it)")
    return schema.today(record)


def check_models(results_dir, record: dict) -> None:
    """An error naming the run to make again when a model its ``record`` lists is not
    in ``results_dir`` as its run kept it (gone, or another file): what reads the
    record would otherwise train again and disagree with the record."""
    for m in record.get("models") or []:
        path = Path(results_dir) / m["path"]
        found = cache.checksum(path) if path.exists() else None
        if found != m["sha256"]:
            why = "is missing" if found is None else f"is not the model it kept (SHA-256 {found[:12]}, not {m['sha256'][:12]})"
            raise cache.CorruptArtifact(
                f"{path} {why}: {of(record)} trained it; make that run again (python -m mbold run --preset "
                f"{record.get('preset')} --notebook {record.get('notebook')} --tasks {record.get('task')} "
                f"--seeds {record.get('seed')} --force)")


def of(record: dict) -> str:
    """The run a record says it is of (its notebook, task and seed)."""
    return stem(record.get("notebook", "?"), record.get("task"), record.get("seed"))


class Figures:
    """Saves a run's figures under one stem: ``Figures(results_dir, stem).save(fig, "strip")``."""

    def __init__(self, results_dir, stem: str):
        self.folder = Path(results_dir) / "figures"
        self.stem = stem
        self.saved: list[str] = []

    def save(self, fig, name: str) -> None:
        path = self.folder / f"{self.stem}-{name}.png"
        cache.atomic_save_figure(fig, path)
        self.saved.append(str(path.name))


def read_record(results_dir, notebook: str, task: str, seed: int) -> dict:
    """The record of one run; a clear error naming the run to do when it is missing."""
    path = Path(results_dir) / "records" / f"{notebook}-{task}-s{seed}.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: run notebook {notebook!r} for task {task!r}, "
                                f"seed {seed} of this preset first (python -m mbold run --notebook {notebook})")
    return _checked(path)
