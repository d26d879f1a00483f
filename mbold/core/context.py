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
cache alone).
"""
from __future__ import annotations

import contextlib
import contextvars
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class Context:
    device: str = "auto"
    progress: bool = True
    models: str | None = None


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
