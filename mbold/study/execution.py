"""Executing one run: its notebook through papermill, with the parameters of its
preset and those the runner injects, then its record checked (no NaN), completed
with what identifies the run (parameters, inputs, code, commit, machine, times),
sealed and put in place atomically. The executed notebook is kept either way
(``.failed.ipynb`` when the run failed). What a stopped run had finished (its
evaluations' kept goals, ``mbold.study.records.progress_dir``, each row naming the machine
that played it) is resumed by the next run of the same fingerprint and upstream, on
any machine, and cleared otherwise. A run given a deadline (``MBOLD_DEADLINE`` in its
kernel, ``mbold.core.context``) that stops at it raises ``Stopped``.
"""
from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import shutil
import tempfile
import time
from collections import Counter
from pathlib import Path

from mbold.core import cache
from mbold.study import provenance, schema
from mbold.study.presets import Run, StudyError, ref
from mbold.study.records import Records, kept_goals, played_by, progress_dir, read_json


class Stopped(StudyError):
    """A run stopped at its deadline, what it finished kept to go on from."""


def execute(records: Records, run: Run, progress: bool = True, upstream: list[Run] = (),
            deadline: float | None = None, force: bool = False) -> dict:
    """Run one notebook into ``records``' results folder; its record lands only if it
    finishes (the previous one stays until then). ``upstream``: the runs it depends
    on, whose fingerprints the record keeps; ``deadline`` (``time.time()`` seconds):
    when the run stops starting goals and training (``Stopped``). ``force``: the run trains
    again every kept model that no other run's record lists (``vouched``), rather than read it."""
    from mbold.study.machine import machine  # torch and MuJoCo load only for a run, not for `plan`

    nb_path, final_path = records.paths(run)
    rec_path = final_path.with_name(f".{final_path.stem}.partial.json")  # what the notebook writes
    nb_path.parent.mkdir(parents=True, exist_ok=True)
    rec_path.parent.mkdir(parents=True, exist_ok=True)
    params = {**run.params, "preset": run.preset, "results_dir": records.results / run.preset, "record_path": rec_path}
    if run.task is not None:
        params.update(task=run.task, seed=run.seed)
    rec_path.unlink(missing_ok=True)
    seen = {ref(u, run.preset): (records.record(u) or {}).get("fingerprint") for u in upstream}
    source_text = run.source.read_text()  # the record's fingerprint is of what ran
    code, commit = run.code(source_text), provenance.commit(records.root)
    progress_folder = progress_dir(records.results / run.preset, run.stem)
    here = machine()
    resumable(progress_folder, {"fingerprint": run.fingerprint(source_text), "upstream": seen})
    kept = records.kept(run)
    if kept:  # said first: what the run goes on from
        print(f"{run.stem}: resumed, after the goals a stopped run kept ({kept})", flush=True)
    start = time.time()
    remake = json.dumps(vouched(records.results / run.preset, run.stem)) if force else None
    with environment(MBOLD_REMAKE=remake):
        record, bad = _until(deadline, run, records, lambda: _papermill(run.notebook, source_text, params, nb_path,
                                                                        rec_path, records, progress))
    if record is None:
        raise RuntimeError(f"{run.stem}: the notebook ran but wrote no record to {rec_path}")
    if bad:
        kept = rec_path.with_name(f".{final_path.stem}.nan.json")
        rec_path.replace(kept)
        raise StudyError(f"{run.stem}: the record has NaN or an infinity at {', '.join(bad[:5])}"
                         + (f" and {len(bad) - 5} more places" if len(bad) > 5 else "")
                         + f"; not recorded (kept as {kept}, the executed notebook as "
                           f"{nb_path.with_suffix('.failed.ipynb')}), the previous record stays")
    try:
        schema.check(run.notebook, record)
    except schema.RecordError as e:
        kept = rec_path.with_name(f".{final_path.stem}.invalid.json")
        rec_path.replace(kept)
        raise StudyError(f"{run.stem}: {e}; not recorded (kept as {kept}), the previous record stays") from None
    nb_path.with_suffix(".failed.ipynb").unlink(missing_ok=True)
    record.update(goals_by_machine=played_on(progress_folder))
    record.update(notebook=run.notebook, task=run.task, seed=run.seed, preset=run.preset, machine=here,
                  params=run.params, params_file=str(run.params_file.relative_to(records.root)),
                  inputs=run.inputs(source_text), code=code, commit=commit,
                  fingerprint=run.fingerprint(source_text), upstream=seen, wall_seconds=time.time() - start,
                  started=time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(start)),
                  finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
    record["seal"] = provenance.seal(record)
    cache.atomic_write_json(final_path, record)
    rec_path.unlink(missing_ok=True)
    inside(progress_folder)
    shutil.rmtree(progress_folder, ignore_errors=True)
    return record


def _papermill(name: str, source_text: str, params: dict, nb_path: Path, rec_path: Path, records: Records,
               progress: bool):
    """Execute the notebook ``name`` (its ``source_text``) with ``params`` through papermill,
    keeping the executed notebook at ``nb_path`` (``.failed.ipynb`` when it failed or
    wrote a record with NaN): (the record it wrote or None, the record's places that
    are not finite). The kernel runs in the checkout, or, for a results folder outside
    it, in a folder where ``results`` is that folder, so that the notebook's
    parameters read ``results/<preset>`` wherever its results are kept."""
    import jupytext
    import papermill as pm
    from traitlets.config import Config

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{name}.ipynb"
        nb = jupytext.reads(source_text, fmt="py:percent")
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
        jupytext.write(nb, src, fmt="ipynb")
        out = Path(tmp) / "out.ipynb"
        cwd = _kernel_folder(records, Path(tmp))
        params = {**params, **{k: _relative(params[k], cwd) for k in ("results_dir", "record_path")}}
        # the kernel talks over Unix sockets in this run's own folder: TCP ports picked free
        # can be taken by another run's kernel or a Dask worker before the kernel binds them
        ipc = Config({"KernelManager": {"transport": "ipc", "ip": str(Path(tmp) / "kernel")}})
        try:
            pm.execute_notebook(str(src), str(out), parameters=params, kernel_name="python3",
                                progress_bar=False, log_output=progress, cwd=str(cwd), config=ipc)
        finally:
            record = read_json(rec_path)
            bad = not_finite(record) if record is not None else []
            if out.exists():  # keep the executed notebook, failed or not, for inspection
                target = nb_path if record is not None and not bad else nb_path.with_suffix(".failed.ipynb")
                cache.atomic_write_bytes(target, out.read_bytes())
    return record, bad


def played_on(folder: Path) -> dict:
    """How many kept goals of a run's evaluations (its progress ``folder``) each
    machine played, by the machine and compute path its rows name."""

    seen = Counter(played_by(e) for entries in kept_goals(folder).values() for e in entries)
    return dict(sorted(seen.items()))


def _until(deadline: float | None, run: Run, records: Records, papermill):
    """``papermill()`` with ``deadline`` given to its kernel (``_deadline``); a notebook
    stopped by it (``context.OutOfTime``) is ``Stopped``, saying what it kept, its
    executed notebook kept beside its progress (``stopped.ipynb``), not as failed."""
    start = time.time()
    try:
        with _deadline(deadline):
            return papermill()
    except Exception as e:
        if getattr(e, "ename", None) != "OutOfTime":  # papermill's error names the notebook's exception
            raise
        failed = records.paths(run)[0].with_suffix(".failed.ipynb")
        if failed.exists():
            folder = progress_dir(records.results / run.preset, run.stem)
            inside(folder)
            folder.mkdir(parents=True, exist_ok=True)
            failed.replace(folder / "stopped.ipynb")
        kept = records.kept(run)
        raise Stopped(f"{run.stem}: stopped at the deadline after {(time.time() - start) / 60:.0f} min "
                      f"({e.evalue})" + (f"; kept {kept}" if kept else "")) from None


def _deadline(deadline: float | None):
    """Within: ``MBOLD_DEADLINE`` set to ``deadline`` for the kernels started (unset for None)."""
    return environment(MBOLD_DEADLINE=None if deadline is None else repr(float(deadline)))


@contextlib.contextmanager
def environment(**values):
    """Within: the environment variables ``values`` set for the kernels started (a None one
    unset), as they were after."""
    before = {k: os.environ.get(k) for k in values}
    _set(values)
    try:
        yield
    finally:
        _set(before)


def _set(values: dict) -> None:
    for k, v in values.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def vouched(results: Path, stem: str) -> list[str]:
    """The SHA-256 of the models that the records in ``results`` other than ``stem``'s list."""
    found = set()
    for path in sorted((results / "records").glob("*.json")):
        record = read_json(path)
        if isinstance(record, dict) and path.stem != stem:
            found |= {m.get("sha256") for m in record.get("models") or [] if isinstance(m, dict)}
    return sorted(found - {None})


def resumable(folder: Path, key: dict) -> None:
    """``folder`` (a run's progress) made ready for a run identified by ``key``: kept
    when it holds the progress of the same key, emptied otherwise."""
    inside(folder)
    seen = read_json(folder / "key.json")
    if seen != key:
        if seen is not None or folder.exists():
            logging.getLogger("mbold").info("%s: not resumed (%s); starting from the first goal", folder,
                                            "another run's progress" if seen else "no key")
        shutil.rmtree(folder, ignore_errors=True)
        cache.atomic_write_json(folder / "key.json", key)


def inside(folder: Path) -> None:
    """A ``StudyError`` when a run's progress ``folder``, or a folder above it up to the
    preset's results, is a link: what the runner clears there would be cleared through it,
    outside the results."""
    folder = Path(folder)
    for above in (folder, folder.parent):  # <preset>/progress/<run>, <preset>/progress
        if above.is_symlink():
            raise StudyError(f"{above} is a link (to {above.resolve()}): the runner clears a run's progress there "
                             f"and would clear what the link points to; make it a folder of the results")


def not_finite(value, path: str = "") -> list[str]:
    """Where a record (nested dicts and lists) holds NaN or an infinity, as ``key.key[i]`` paths."""
    if isinstance(value, float) and not math.isfinite(value):
        return [path or "(the record)"]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in not_finite(v, f"{path}.{k}" if path else str(k))]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in not_finite(v, f"{path}[{i}]")]
    return []


def _kernel_folder(records: Records, tmp: Path) -> Path:
    """Where a notebook's kernel runs: the checkout when the results are in it, else
    ``tmp``, with ``results`` in it a link to the results folder."""
    if records.results.resolve().is_relative_to(records.root.resolve()):
        return records.root
    (tmp / "results").symlink_to(records.results.resolve(), target_is_directory=True)
    return tmp


def _relative(path: Path, cwd: Path) -> str:
    """``path`` as the kernel in ``cwd`` reads it: relative, through ``cwd/results`` when
    that is a link to the results folder."""
    path, link = path.resolve(), cwd / "results"
    if link.is_symlink() and path.is_relative_to(link.resolve()):
        return str(Path("results") / path.relative_to(link.resolve()))
    return str(path.relative_to(cwd.resolve()))


class _CheckedParameters(logging.Filter):
    """Drops papermill's "Passed unknown parameter" warning: the study has checked every
    parameter against the notebook's parameters cell before the run (``mbold.study.presets``),
    and papermill's own check does not read annotations such as ``int | None``, so it
    warns of parameters the notebook has."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Passed unknown parameter")


logging.getLogger("papermill").addFilter(_CheckedParameters())
