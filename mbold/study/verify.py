"""Replaying committed goals: do the committed models, used again here by today's code,
give the outcomes the records hold? The check a receiver of results runs.

    python -m mbold verify --preset cpu --goals 3 [--notebook NAME ...] [--tasks T ...] [--seeds S ...]

Each run of the selection with a record has its notebook executed again in a replay
(``mbold.study.replay``): its evaluations play their first ``goals`` goals from the models
the results keep (read by their SHA-256; nothing kept is trained again), and a learner
that keeps no model (Dreamer's) is trained again for its first rows of log, compared with
its record's learning curve, and its goals are not replayed. A goal whose row names this
machine's compute path must give its row exactly or to ``replay.ROUNDING``; a goal of
another path counts towards an agreement rate of its success. A record that cannot be
read (its seal broken, a model it lists missing or another) or whose replay fails is
named (``skip``); the command's exit status is 1 for any difference or skip. The datasets
are collected where the cache has none. Each task's runs can be replayed by a process of
its own, beside the others.

What each run's replay found is kept in ``results/<preset>/verified.json`` (``records.VERIFIED``), by
run: the seal of the record replayed, the commit and machine, when, how many goals, and
each line said; ``plan`` names the records this report does not vouch for (never
verified, or verified as another record). The seals are digests, not signatures: they
catch a record or a kept goal changed by accident, not one recomputed by whoever changed
it; the replay is what checks the numbers.
"""
from __future__ import annotations

import time
from pathlib import Path

from filelock import FileLock

from mbold.core import cache
from mbold.study import provenance
from mbold.study import records as records_
from mbold.study.machine import label, machine, path_of
from mbold.study.presets import StudyError
from mbold.study.replay import Replayed, evaluations, learner_difference, played_again, threads


def verify(study, preset: str, goals: int = 3, notebooks=None, out=print, tasks=None, seeds=None) -> list[Replayed]:
    """Every run of ``preset`` (of ``notebooks``, ``tasks`` and ``seeds``, if given) with a
    record in ``study``'s results, its first ``goals`` goals played again (``Replayed``), a
    line said for each evaluation, for each learner that keeps no model and for each run
    that could not be replayed."""
    runs = _selection(study, preset, goals, notebooks, tasks, seeds)
    state, done = study.status(study.plan(preset)), []
    for run in runs:
        try:  # the record checked (its seal, its run) and the models it lists
            rec = records_.read_record(study.results / preset, run.notebook, run.task, run.seed)
            records_.check_models(study.results / preset, rec)
            here = label({**machine(), "torch_threads": threads(rec)})
            played, entries, ended = played_again(study, run, rec, [], goals, rows=2)
        except Exception as e:  # noqa: BLE001  (a record or a replay that fails is named, and the others go on)
            why = f"{getattr(e, 'ename', type(e).__name__)}: {getattr(e, 'evalue', e)}"
            mine = [Replayed(run.stem, "", note=why, failed=True)]
        else:
            mine = [] if ended else evaluations(run, rec, played, goals, here)
            made_on = path_of(label(rec["machine"])) if rec.get("machine") else ""
            for e in (e for e in entries if "played" in e):
                name, said = learner_difference(e, rec)
                other = bool(said) and made_on != path_of(here)  # trained in another arithmetic: not the same bits
                mine.append(Replayed(run.stem, name, note=(
                    f"its first {len(e['played'])} log rows trained here, the record's on another path ({made_on}): "
                    f"not compared to the bit ({said})" if other else said or
                    f"its first {len(e['played'])} log rows as recorded")
                    + ("; its goals not replayed, its model not kept" if ended else ""), failed=bool(said) and not other))
            if not mine:  # a1: no evaluation, its model read
                mine = [Replayed(run.stem, "", note="no evaluation to replay; its notebook ran again to its end on "
                                                    "the models its record lists")]
        stale = f"  (the record is not up to date: {state[run.stem]})" if state.get(run.stem) else ""
        for r in mine:
            out(r.line() + stale)
        done += mine
        _report(study, preset, run.stem, mine, goals)
    return done


def _report(study, preset: str, stem: str, replayed: list[Replayed], goals: int) -> None:
    """The run's replay written into the preset's report, under a lock: a process per task
    may verify beside the others."""
    results = study.results / preset
    rec = records_.read_json(results / "records" / f"{stem}.json") or {}
    with FileLock(str(results / f".{records_.VERIFIED}.lock")):
        _entry(results, stem, rec, replayed, goals, study.root)


def _entry(results: Path, stem: str, rec: dict, replayed: list[Replayed], goals: int, root: Path) -> None:
    runs = records_.verified(results)
    runs[stem] = {"seal": rec.get("seal"), "ok": all(r.ok for r in replayed), "goals": goals,
                  "at": time.strftime("%Y-%m-%dT%H:%M:%S"), "commit": provenance.commit(root),
                  "machine": label(machine()), "lines": [r.line() for r in replayed]}
    cache.atomic_write_json(results / records_.VERIFIED, {"runs": dict(sorted(runs.items()))})


def _selection(study, preset: str, goals: int, notebooks, tasks, seeds) -> list:
    """The runs of the selection with a record, checked before anything is replayed."""
    if type(goals) is not int or goals < 1:
        raise StudyError(f"verify: --goals must be a positive number of goals, got {goals!r}")
    every = study.plan(preset)
    wide = sorted({r.notebook for r in every if r.task is None} & set(notebooks or ()))
    if wide:
        raise StudyError(f"verify: {wide} run once for the whole preset and plan nothing: nothing to replay")
    known = {r.task for r in every if r.task}
    if set(tasks or ()) - known:
        raise StudyError(f"verify: no task {sorted(set(tasks) - known)} in preset {preset!r}; its tasks are "
                         f"{sorted(known)}")
    known_seeds = {r.seed for r in every if r.seed is not None}
    if set(seeds or ()) - known_seeds:
        raise StudyError(f"verify: no seed {sorted(set(seeds) - known_seeds)} in preset {preset!r}; "
                         f"its seeds are {sorted(known_seeds)}")
    runs = [r for r in study.plan(preset, notebooks) if r.task is not None and (not tasks or r.task in tasks)
            and (not seeds or r.seed in seeds) and study.paths(r)[1].exists()]
    if not runs:
        raise StudyError(f"verify: no record of the selection in {study.results / preset}: nothing to replay")
    return runs
