"""Where large artifacts live, and how every artifact is written.

Datasets, test goals and checkpoints go to a cache outside the checkout:
``$MBOLD_CACHE`` if set, else ``$XDG_CACHE_HOME/mbold``, else ``~/.cache/mbold``.
An artifact's folder is named by a hash of everything its content depends on: its
parameters and the code that computes it (``mbold.core.code.digest``: the syntax
trees, without docstrings, of the module that computes it and of everything it
imports, so a comment or docstring does not count), so
the same parameters and code find the same artifact and a change to either makes
a new one.
Every file is written to a temporary name and renamed into place, so an
interrupted write never leaves a truncated artifact behind.
"""
from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from mbold.core.code import digest as code_digest


def root() -> Path:
    if os.environ.get("MBOLD_CACHE"):
        return Path(os.environ["MBOLD_CACHE"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mbold"


def digest(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:12]


class DiskFull(OSError):
    """Not enough free space for an artifact, found before or while writing it."""


def check_space(folder: Path, needed: int, what: str) -> None:
    """A ``DiskFull`` naming ``folder`` when fewer than ``needed`` bytes are free there."""
    free = shutil.disk_usage(folder).free
    if needed > free:
        raise DiskFull(errno.ENOSPC, f"{folder}: not enough free space for {what}: it needs {size(needed)} more, "
                                     f"{size(free)} are free")


def size(n: float) -> str:
    """``n`` bytes for people: ``2.4 MB``."""
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000


class CorruptArtifact(RuntimeError):
    """An artifact in the cache that fails its check (checksum, shape, finite values)."""


def checksum(path) -> str:
    """sha256 of a file's bytes, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 26), b""):
            h.update(block)
    return h.hexdigest()


def move_aside(path) -> Path:
    """Rename a corrupt artifact (file or folder) to ``<name>.corrupt[-k]`` beside it,
    kept for inspection; returns the new path."""
    path = Path(path)
    target, k = path.with_name(path.name + ".corrupt"), 1
    while target.exists():
        target, k = path.with_name(f"{path.name}.corrupt-{k}"), k + 1
    os.replace(path, target)
    return target


def folder(kind: str, name: str, key: dict, code: str | None = None) -> Path:
    """Where ``path`` keeps the artifact, without making anything."""
    if code:
        key = {**key, "code": code_digest(code)}
    return root() / kind / f"{name}-{digest(key)}"


def path(kind: str, name: str, key: dict, code: str | None = None) -> Path:
    """The folder of one artifact, created with its key beside it; ``code`` names the
    module that computes it: the digest of the code importing it runs
    (``mbold.core.code.digest``) joins the key."""
    if code:
        key = {**key, "code": code_digest(code)}
    where = folder(kind, name, key)
    where.mkdir(parents=True, exist_ok=True)
    if not (where / "key.json").exists():
        atomic_write_text(where / "key.json", json.dumps(key, sort_keys=True, indent=1, default=str))
    return where


def _tmp(target: Path, suffix: str = "") -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=suffix + ".tmp")
    os.close(fd)
    return Path(tmp)


def _raise_if_full(error: OSError, target: Path, nbytes: int) -> None:
    """A ``DiskFull`` naming the folder when ``error`` is a full disk."""
    if error.errno == errno.ENOSPC:
        raise DiskFull(errno.ENOSPC, f"{target.parent}: the disk is full: {target.name} ({size(nbytes)}) could not "
                                     f"be written, {size(shutil.disk_usage(target.parent).free)} are free") from error


def atomic_write_bytes(target, data: bytes) -> None:
    target = Path(target)
    tmp = _tmp(target)
    try:
        tmp.write_bytes(data)
        os.replace(tmp, target)
    except OSError as e:
        _raise_if_full(e, target, len(data))
        raise
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(target, text: str) -> None:
    atomic_write_bytes(target, text.encode())


def atomic_write_json(target, obj) -> None:
    atomic_write_text(target, json.dumps(obj, indent=1, sort_keys=True, default=_jsonable) + "\n")


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def atomic_savez(target, **arrays) -> None:
    target = Path(target)
    tmp = _tmp(target)
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, target)
    except OSError as e:
        _raise_if_full(e, target, sum(np.asarray(a).nbytes for a in arrays.values()))
        raise
    finally:
        tmp.unlink(missing_ok=True)


def atomic_save_figure(fig, target) -> None:
    target = Path(target)
    tmp = _tmp(target, target.suffix)
    try:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format=target.suffix.lstrip("."))
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
