"""Where a trained model is kept in the results, and how it is read from there.

``mbold.learning.train`` trains a model in the cache; where the run context names a
models folder (``mbold.core.context``: the runner's ``results/<preset>/models``) the
model is kept there too (``write``), under ``<kind>/<name>-<task>-<key>.safetensors``
(``path``), beside a sidecar ``.json`` with its SHA-256, its training log and its
config, so that any machine reads the same model and what it cost without training
it (``read``). Safetensors holds tensors and nothing that runs. Each model kept or
read is reported on ``MODELS`` (``mbold.study.session`` lists them in the record).

A model's name holds a digest of the code that trained it. Where a requalification
(``mbold.study.requalify``) finds that today's code, which names it otherwise, trains
the same model, it is not copied: a small ``<today's name>.alias`` beside it names the
file that holds it (``alias``), and ``found`` follows it, so that the same bytes are
kept once however often the code around them moves.
"""
from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

import pandas as pd

from mbold.core import cache, context

MODELS = logging.getLogger(f"{__name__}.model")  # each model kept in or read from the models folder
MODELS.setLevel(logging.INFO)


def path(run_dir: Path) -> Path | None:
    """Where the run context's models folder keeps the model of the cache folder
    ``run_dir`` (``<kind>/<name>-<task>-<key>.safetensors``), or None without one."""
    where = context.current().models
    return Path(where) / run_dir.parent.name / f"{run_dir.name}.safetensors" if where else None


def found(kept: Path | None) -> Path | None:
    """The file that holds the model today's code names ``kept``: ``kept`` itself, or the
    file its alias names; None when there is neither."""
    if kept is None or kept.exists():
        return kept
    link = kept.with_suffix(".alias")
    if not link.exists():
        return None
    named = json.loads(link.read_text()).get("model")
    target = kept.parents[1] / named if isinstance(named, str) and "/" in named and ".." not in named else None
    if target is None or not target.is_file():
        raise cache.CorruptArtifact(f"{link}: names {named!r}, which is no model of {kept.parents[1]}; run again "
                                    f"the run whose record lists it (its `models`) with --force")
    return target


def alias(today: Path, kept: Path, sha: str) -> None:
    """``today`` (a name today's code gives the model) made to name the model kept at
    ``kept`` (same models folder), whose SHA-256 is ``sha``: a file ``<today>.alias``."""
    if today == kept:
        return
    cache.atomic_write_json(today.with_suffix(".alias"), {"model": str(kept.relative_to(kept.parents[1])),
                                                          "sha256": sha})


def write(learner, target: Path, log: pd.DataFrame, cfg, desc: str, trained: bool = True) -> None:
    """The learner's ``weights()`` (what planning and evaluation read: no optimiser
    states) written to ``target`` in safetensors, a format that holds tensors and
    nothing that runs, beside ``<target>.json``: its SHA-256, its training log and
    config, so that another machine reads the same model and its cost without
    training it, and where it was trained (the run context's ``machine``). Reported on
    ``MODELS``, with whether this process ``trained`` it."""
    from safetensors.torch import save

    tensors = {k: v.detach().cpu().contiguous() for k, v in learner.weights().items()}
    blob = save(tensors, metadata={"learner": desc})
    cache.atomic_write_bytes(target, blob)
    target.with_suffix(".alias").unlink(missing_ok=True)  # the name holds a model of its own now
    sha = hashlib.sha256(blob).hexdigest()
    cache.atomic_write_json(sidecar(target), {"sha256": sha, "bytes": len(blob), "learner": desc,
                                               "config": type(cfg).__name__, "trained_on": context.current().machine,
                                               "log": {"columns": list(log.columns), "values": [log[c].tolist() for c in log.columns]}})
    _report(target, sha, len(blob), trained=trained)


def read(learner, target: Path, desc: str, cfg) -> pd.DataFrame:
    """The model kept at ``target`` loaded into ``learner`` (``load_weights``) once its
    SHA-256 is the one written beside it; returns its training log. A file that is
    not what was kept is an error naming it: the records that used it planned with
    the model it was. Says what it read, so that a log never reads as though it trained
    the model here."""
    side = sidecar(target)
    meta = json.loads(side.read_text()) if side.exists() else None
    blob = target.read_bytes()
    sha = hashlib.sha256(blob).hexdigest()
    if meta is None or sha != meta["sha256"]:
        raise cache.CorruptArtifact(
            f"{target}: not the model that was kept (its SHA-256 {sha[:12]} against "
            f"{(meta or {}).get('sha256', 'none recorded')[:12]} in {side.name}): the records that planned with it "
            f"used another; run again the run whose record lists it (its `models`) with --force")
    from safetensors.torch import load

    learner.load_weights({k: v.to(learner.device) for k, v in load(blob).items()})
    _report(target, sha, len(blob), trained=False)
    print(f"{desc}: read from {target.parent.name}/{target.name} (SHA-256 {sha[:12]}), trained "
          f"{'on ' + meta['trained_on'] if meta.get('trained_on') else 'by an earlier run'}; not trained here", flush=True)
    return pd.DataFrame(dict(zip(meta["log"]["columns"], meta["log"]["values"])))


def listed(target: Path) -> None:
    """The model kept at ``target`` (or its alias's) reported on ``MODELS`` as read, where it
    is there: a model kept along a training that an earlier invocation went through."""
    held = found(target)
    if held is not None:
        meta = json.loads(sidecar(held).read_text())
        _report(held, meta["sha256"], meta["bytes"], trained=False)


def remade(kept: Path) -> bool:
    """Whether the run (``run --force``: the run context's ``remake``) trains the model kept at
    ``kept`` again: no other run's record lists it as it is kept."""
    vouched = context.current().remake
    if vouched is None:
        return False
    try:
        sha = json.loads(sidecar(kept).read_text())["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        sha = None
    if sha in vouched:
        return False
    MODELS.info("%s: trained again (--force), as no other run's record lists it", kept)
    return True


def sidecar(target: Path) -> Path:
    return target.with_suffix(".json")


def _report(target: Path, sha: str, size: int, trained: bool) -> None:
    MODELS.info("%s: %s", target, sha[:12], extra={"model": {"path": str(target), "sha256": sha, "bytes": size,
                                                               "trained_here": trained}})
