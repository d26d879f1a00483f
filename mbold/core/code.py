"""Which of the study's code a computation runs, and a digest of it.

- ``closure(name)``: the ``mbold`` modules that importing ``name`` runs: the module,
  every package above it (importing ``mbold.envs.sawyer`` runs ``mbold/__init__.py``
  and ``mbold/envs/__init__.py``) and, in turn, whatever they import anywhere in
  their text (a function's lazy import included).
- ``digests(names)``: each module's digest, of its syntax tree without docstrings,
  so that a comment or a docstring changes nothing and any other edit shows.
- ``digest(*names)``: one digest of the code of ``names`` and their closures, the
  part of a cache key that says which code made an artifact; ``digest_from(known,
  *names)``: the same as code of other module digests (a record's) gave it.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
from pathlib import Path

PACKAGE = "mbold"


def closure(*names: str, strict: bool = True) -> set[str]:
    """``names``, the packages above them and everything they import, transitively;
    a name that is no module is a ``ValueError`` (with ``strict=False``, left out)."""
    seen: set[str] = set()
    for name in names:
        if strict:
            origin(name)
        _closure(name, seen)
    return seen


def digest(*names: str) -> str:
    """The digest of the code that importing ``names`` runs (``closure``)."""
    h = hashlib.sha256()
    for name, value in digests(closure(*names)).items():
        h.update(f"{name}={value};".encode())
    return h.hexdigest()[:16]


def digest_from(known: dict, *names: str) -> str | None:
    """``digest(*names)`` as code whose module digests were ``known`` (a record's ``code``:
    every module its notebook ran) gave it, over today's closure of ``names`` less the
    modules ``known`` lacks: a module added since (a split, a new declaration) was not
    imported then. None where ``known`` lacks one of ``names`` itself. Where the closure
    lost a module since, the digest is not the one then, and what it names is not found."""
    if any(name not in known for name in names):
        return None
    h = hashlib.sha256()
    for name in sorted(m for m in closure(*names) if m in known):
        h.update(f"{name}={known[name]};".encode())
    return h.hexdigest()[:16]


def digests(names) -> dict[str, str]:
    """``{module: digest}`` of each of ``names``, sorted by name."""
    return {name: _digest(name, origin(name).read_text()) for name in sorted(names)}


def imports(tree: ast.AST, package: str | None) -> set[str]:
    """The ``mbold`` modules a syntax tree imports; ``package``: the package that
    relative imports are relative to (None: they are left out)."""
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


def origin(name: str) -> Path:
    """The source file of the module ``name``; a ``ValueError`` naming it when it has none."""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.origin:
        raise ValueError(f"no source for module {name!r}")
    return Path(spec.origin)


def _closure(name: str, seen: set) -> None:
    parts = name.split(".")
    for i in range(1, len(parts) + 1):
        mod = ".".join(parts[:i])
        if mod in seen or not _is_module(mod):
            continue
        seen.add(mod)
        path = origin(mod)
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for sub in imports(_parse(path.read_text()), package):
            _closure(sub, seen)


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


# parsed once per text: reading a file is cheap, parsing it is not
@functools.lru_cache(maxsize=512)
def _parse(text: str) -> ast.AST:
    return ast.parse(text)


@functools.lru_cache(maxsize=512)
def _digest(name: str, text: str) -> str:
    return hashlib.sha256(name.encode() + _tree_text(text).encode()).hexdigest()[:16]


def _tree_text(text: str) -> str:
    """The syntax tree of Python source ``text``, docstrings left out, as text."""
    tree = ast.parse(text)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(body, list) and body and isinstance(body[0], ast.Expr)
                and isinstance(getattr(body[0], "value", None), ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree)
