"""The whole smoke preset, run once per test session through the runner, two runs at a
time as `make smoke` runs it, for the test files that read it (``test_smoke.py``,
``test_smoke_bounded.py``, ``test_smoke_scale.py``, ``test_smoke_replays.py``).

Under pytest-xdist the first worker to ask runs it while holding a file lock in the
session's folder, above every worker's own; a worker that asks meanwhile waits for it
and then reads what it left: the results folder, the cache the study filled (its
datasets and trained models) and the records the run returned. The tests that read
the study set ``MBOLD_CACHE`` to that cache, as the run had it.
"""
import json
import os
from dataclasses import dataclass
from pathlib import Path

import pytest
from filelock import FileLock

from mbold.core import cache
from mbold.study.runner import Study


@dataclass(frozen=True)
class Made:
    results: Path  # results/smoke of the study
    cache: Path  # the MBOLD_CACHE it ran with
    records: list  # the records the run returned, in its order

    @property
    def study(self) -> Study:
        return Study(results=self.results.parent)


class SmokeRecords(dict):
    """The smoke run's records of seed 0 by (notebook, task); ``every`` holds all of
    them by their run's stem, as the run returned them."""

    def __init__(self, records: list[dict]):
        super().__init__({(r["notebook"], r["task"]): r for r in records if r.get("seed") in (0, None)})
        self.every = {r["notebook"] if r["task"] is None else f"{r['notebook']}-{r['task']}-s{r['seed']}": r
                      for r in records}


def made(tmp_path_factory) -> Made:
    """The session's smoke study: run here if no worker has run it yet."""
    base = tmp_path_factory.getbasetemp()
    folder = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "smoke-study"
    folder.mkdir(exist_ok=True)
    listed = folder / "records.json"
    with FileLock(str(folder / ".lock")):
        if not listed.exists():
            with pytest.MonkeyPatch.context() as env:
                env.setenv("MBOLD_CACHE", str(folder / "cache"))
                records = Study(results=folder / "results").run("smoke", progress=False, jobs=2)
            cache.atomic_write_text(listed, json.dumps(records))
    return Made(folder / "results" / "smoke", folder / "cache", json.loads(listed.read_text()))
