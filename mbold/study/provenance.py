"""What a run computed with, and whether its record is the one it wrote.

- ``modules(source)``: the ``mbold`` modules a notebook runs: those its cells import
  (its declaration aside, ``without_study``)
  and, in turn, those they import (anywhere in a module, a function's lazy import
  included), with every package above them (importing ``mbold.envs.sawyer`` runs
  ``mbold/__init__.py`` and ``mbold/envs/__init__.py``).
- ``computing(names)``: ``names`` less the modules that judge outcomes (``JUDGING``:
  the statistics and the sentences beside MBOLD). A run's record keeps its per-goal
  outcomes and the tables judge them by today's rule, so an edit there makes the
  tables and the findings stale, not the runs: no record keeps a sentence that
  judges it; the notebook printed them by the rule of the day it ran, the findings
  page renders them from the records by today's (``mbold.analysis.findings``).
- ``code(names)``: each module's digest (``mbold.core.code.digests``: its syntax
  tree without docstrings, as in the cache's keys), so that a comment or a
  docstring changes nothing and any other edit shows, named.
- ``seal(record)``: a digest of a record's contents, kept in the record as ``seal``;
  ``sealed(record)`` says whether the record still holds what its run wrote.
- ``commit(root)``: the checkout's git commit, ``+`` when its files differ from it.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import json
import subprocess
from pathlib import Path

from mbold.core import cache
from mbold.core import code as code_


def modules(source: str) -> list[str]:
    """The ``mbold`` modules the notebook ``source`` (jupytext percent text) runs, sorted."""
    return list(_modules(source))


@functools.lru_cache(maxsize=64)
def _modules(source: str) -> tuple[str, ...]:
    import jupytext

    nb = jupytext.reads(without_study(source), fmt="py:percent")
    found: set[str] = set()
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        # IPython's magics and shell lines are not Python; they import nothing of ours
        text = "\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in cell.source.splitlines())
        try:
            tree = ast.parse(text)
        except SyntaxError as e:  # where it is in the notebook's own text
            line = source[:max(source.find(cell.source), 0)].count("\n") + (e.lineno or 1)
            raise SyntaxError(f"line {line}: {e.msg}: {(e.text or '').strip()!r}") from None
        found |= code_.closure(*code_.imports(tree, None), strict=False)
    return tuple(sorted(found))


def without_study(source: str) -> str:
    """A notebook's ``source`` less its declaration, the cell tagged ``study``
    (``mbold.study.manifest.study_cell``): what the study knows of the notebook, not what
    it computes."""
    from mbold.study.manifest import study_cell

    start, end = study_cell(source)
    if start < 0:
        return source
    head, tail = source[:start].rstrip("\n"), source[end:]
    return head + ("\n\n" + tail if tail else "\n")


JUDGING = ("mbold.analysis",)


def computing(names) -> list[str]:
    """``names`` less the modules of ``JUDGING`` (and their package)."""
    return [n for n in names if not any(n == j or n.startswith(j + ".") for j in JUDGING)]


def code(names) -> dict[str, str]:
    """``{module: digest}`` of ``names`` (``mbold.core.code.digests``)."""
    return code_.digests(names)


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
