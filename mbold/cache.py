"""Where large artifacts live, and how every artifact is written.

Datasets, test goals and checkpoints go to a cache outside the checkout:
``$MBOLD_CACHE`` if set, else ``$XDG_CACHE_HOME/mbold``, else ``~/.cache/mbold``.
An artifact's folder is named by a hash of everything its content depends on, so
the same parameters find the same artifact and changed parameters make a new one.
Every file is written to a temporary name and renamed into place, so an
interrupted write never leaves a truncated artifact behind.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np


def root() -> Path:
    if os.environ.get("MBOLD_CACHE"):
        return Path(os.environ["MBOLD_CACHE"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mbold"


def digest(key: dict) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:12]


def path(kind: str, name: str, key: dict) -> Path:
    """The folder of one artifact, created with its key beside it."""
    folder = root() / kind / f"{name}-{digest(key)}"
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "key.json").exists():
        atomic_write_text(folder / "key.json", json.dumps(key, sort_keys=True, indent=1, default=str))
    return folder


def _tmp(target: Path, suffix: str = "") -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=suffix + ".tmp")
    os.close(fd)
    return Path(tmp)


def atomic_write_bytes(target, data: bytes) -> None:
    target = Path(target)
    tmp = _tmp(target)
    try:
        tmp.write_bytes(data)
        os.replace(tmp, target)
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
