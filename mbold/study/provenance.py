"""What a run computed with, and whether its record is the one it wrote.

- ``modules(source)``: the ``mbold`` modules a notebook runs: those its cells import
  and, in turn, those they import (anywhere in a module, a function's lazy import
  included), with every package above them (importing ``mbold.envs.sawyer`` runs
  ``mbold/__init__.py`` and ``mbold/envs/__init__.py``).
- ``code(names)``: each module's digest, ``cache.code_digest``'s (its syntax tree
  without docstrings, the digest the cache's keys use), so that a comment or a
  docstring changes nothing and any other edit shows, named.
- ``seal(record)``: a digest of a record's contents, kept in the record as ``seal``;
  ``sealed(record)`` says whether the record still holds what its run wrote.
- ``commit(root)``: the checkout's git commit, ``+`` when its files differ from it.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import json
import subprocess
from pathlib import Path

from mbold.core import cache

PACKAGE = "mbold"


def modules(source: str) -> list[str]:
    """The ``mbold`` modules the notebook ``source`` (jupytext percent text) runs, sorted."""
    return list(_modules(source))


@functools.lru_cache(maxsize=64)
def _modules(source: str) -> tuple[str, ...]:
    import jupytext

    nb = jupytext.reads(source, fmt="py:percent")
    found: set[str] = set()
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        # IPython's magics and shell lines are not Python; they import nothing of ours
        text = "\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in cell.source.splitlines())
        for name in _imports(ast.parse(text), None):
            found |= _closure(name)
    return tuple(sorted(found))


def code(names) -> dict[str, str]:
    """``{module: digest}`` of ``names``."""
    out = {}
    for name in sorted(names):
        path = _origin(name)
        out[name] = _digest(name, str(path), path.stat().st_mtime_ns)
    return out


def changed(now: dict, then: dict | None) -> list[str]:
    """The modules whose digest differs between ``then`` (a record's) and ``now``,
    those used only then or only now included."""
    then = then or {}
    return sorted(m for m in set(now) | set(then) if now.get(m) != then.get(m))


def seal(record: dict) -> str:
    """The digest of ``record`` without its ``seal``, of the JSON it is stored as."""
    body = {k: v for k, v in record.items() if k != "seal"}
    text = json.dumps(json.loads(json.dumps(body, default=cache._jsonable)), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def sealed(record: dict) -> bool | None:
    """True when ``record`` holds what was sealed, False when it was changed since,
    None when it has no seal."""
    if "seal" not in record:
        return None
    return record["seal"] == seal(record)


def commit(root: Path) -> str | None:
    """The git commit of the checkout at ``root`` (``+`` appended when tracked files
    differ from it), or None outside a git checkout."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=30, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=30, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+" if dirty else "")


def _origin(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.origin:
        raise ValueError(f"no source for module {name!r}")
    return Path(spec.origin)


@functools.lru_cache(maxsize=512)
def _digest(name: str, path: str, mtime_ns: int) -> str:
    return cache.module_digest(name, Path(path))


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _imports(tree: ast.AST, package: str | None) -> set[str]:
    """The ``mbold`` modules a syntax tree imports; ``package``: the package that
    relative imports are relative to."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == PACKAGE}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                if package is None:
                    continue
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            if base.split(".")[0] != PACKAGE:
                continue
            subs = {f"{base}.{a.name}" for a in node.names if _is_module(f"{base}.{a.name}")}
            out |= subs or {base}
            out.add(base)
    return out


def _closure(name: str, seen: set | None = None) -> set[str]:
    """``name``, the packages above it and everything they import, transitively."""
    seen = set() if seen is None else seen
    parts = name.split(".")
    for i in range(1, len(parts) + 1):
        mod = ".".join(parts[:i])
        if mod in seen or not _is_module(mod):
            continue
        seen.add(mod)
        path = _origin(mod)
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for sub in _imports(_parse(str(path), path.stat().st_mtime_ns), package):
            _closure(sub, seen)
    return seen


@functools.lru_cache(maxsize=512)
def _parse(path: str, mtime_ns: int) -> ast.AST:
    return ast.parse(Path(path).read_text())
