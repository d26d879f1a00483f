"""Result records and figures written by the notebooks.

A notebook run writes one JSON record (``write_record``) with its metrics; the
runner adds what identifies the run (notebook, task, seed, parameters, wall time)
and seals it. Reading a record whose seal no longer matches is an error.
Figures go to ``results/<preset>/figures/<notebook>-<task>-s<seed>-<name>.png``.
What an unfinished run has done so far (``mbold.evaluate``'s kept goals) goes to
``results/<preset>/progress/<stem>/`` until its record lands (``progress_dir``).
"""
from __future__ import annotations

import json
from pathlib import Path

from mbold import cache


def write_record(path, **metrics) -> dict:
    cache.atomic_write_json(Path(path), metrics)
    return metrics


def progress_dir(results_dir, stem: str) -> Path:
    """Where the run ``stem`` keeps its finished goals while it runs: the runner
    clears it when the run's fingerprint, its upstream or the machine's kind changes,
    and removes it once the record lands (``mbold.execution``)."""
    return Path(results_dir) / "progress" / stem


def read_records(results_dir, notebook: str | None = None) -> list[dict]:
    folder = Path(results_dir) / "records"
    recs = [_checked(p) for p in sorted(folder.glob("*.json")) if not p.name.startswith(".")]
    return [r for r in recs if notebook is None or r.get("notebook") == notebook]


def _checked(path: Path) -> dict:
    """The record at ``path``; an error naming it when it was changed after its run
    wrote it (its seal no longer matches: ``mbold.provenance``)."""
    from mbold import provenance

    record = json.loads(path.read_text())
    if provenance.sealed(record) is False:
        raise ValueError(f"{path}: the record was changed after its run wrote it (its seal does not match); "
                         f"run it again (python -m mbold plan names it)")
    return record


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
