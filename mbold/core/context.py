"""What the science computes on and what it shows, set once by whoever runs it.

Training, planning and evaluation read the device and whether to draw progress bars
from here, not from their arguments: a notebook's session sets them for its kernel,
a script or a test for a block of code::

    with context.using(device="cpu", progress=False):
        learner, log = qfunction.fit("reach", dataset)

``device``: a torch device name, or ``"auto"`` (CUDA when there is a GPU, else the
CPU). ``progress``: progress bars on stderr. ``models``: a folder where each trained
model is kept once trained and read from before it is trained again
(``mbold.learning.train``; the runner's ``results/<preset>/models``), or None (the
cache alone). ``deadline``: when the run's time is spent (``time.time()`` seconds, from
``python -m mbold run --for``), or None: a kept evaluation starts no goal, and training
no stretch of updates up to its next log row, that it cannot end before it
(``ensure_time``); what was finished is kept and the next run goes on from there.
``machine``: what a kept goal's row names as the machine and compute path that played
it, or None. ``replay``: a replay of a run (``mbold.study.replay``, for ``verify`` and
``requalify``), or None: ``{"goals": N, "rows": R, "learners": [...], "code": {...}, "out": path}``:
every evaluation plays its first N goals alone, each learner named in ``learners``
is trained again for its first R log rows and compared with the training log kept
beside its model (``mbold.learning.train``), a model is found by the name the code
of ``code`` (the record's) gave it where today's code names it otherwise, and what
was replayed is written to ``out``. ``remake``: under ``run --force``, the SHA-256 of
the models that other runs' records list, or None: a model kept in the models folder
with another SHA-256 is trained again rather than read (``mbold.learning.train``).
"""
from __future__ import annotations

import contextlib
import contextvars
import time
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class Context:
    device: str = "auto"
    progress: bool = True
    models: str | None = None
    deadline: float | None = None
    machine: str | None = None
    replay: dict | None = None
    remake: tuple | None = None


class OutOfTime(Exception):
    """What was to start next would not end before the run context's deadline; what
    was finished before it is kept."""


_CURRENT: contextvars.ContextVar[Context] = contextvars.ContextVar("mbold.context", default=Context())


def current() -> Context:
    return _CURRENT.get()


def enter(**changes) -> contextvars.Token:
    """The context changed by ``changes`` from now on; ``leave(token)`` restores it."""
    unknown = set(changes) - set(Context.__dataclass_fields__)
    if unknown:
        raise TypeError(f"context: unknown setting(s) {sorted(unknown)}; the settings are "
                        f"{sorted(Context.__dataclass_fields__)}")
    return _CURRENT.set(replace(current(), **changes))


def leave(token: contextvars.Token) -> None:
    _CURRENT.reset(token)


@contextlib.contextmanager
def using(**changes):
    """Within: the context changed by ``changes``."""
    token = enter(**changes)
    try:
        yield current()
    finally:
        leave(token)


def ensure_time(needed: float | None, what: str) -> None:
    """An ``OutOfTime`` naming ``what`` when the context has a deadline and fewer than
    ``needed`` seconds are left before it (``needed`` None, not known yet: only once
    the deadline has passed)."""
    deadline = current().deadline
    if deadline is None:
        return
    left = deadline - time.time()
    if left <= 0 or (needed is not None and needed > left):
        raise OutOfTime(f"{what} would take about {needed or 0:.0f} s and {max(0.0, left):.0f} s are left "
                        f"before the run's deadline; stopped, what was finished is kept")
