"""The allowed values of the study's enumerated settings, in one place: the library's
configs check their fields against them (``mbold.settings.check``)."""
from __future__ import annotations

import re

CQL_GAPS = ("release", "density")  # A.1's CQL gap: the release's logsumexp - log N, or CQL(H)'s
ACTION_JOINS = ("fc1", "features")  # where the action enters the critic
ENCODERS = ("appendix", "release")  # the image encoder's variant
IMAGE_RANGES = ("symmetric", "unit")  # images in [-1, 1] or [0, 1]
PRECISIONS = ("auto", "float32", "bfloat16")  # a learner's forward pass (mbold.train.autocast)
CEM_EXECUTED = ("best", "mean")  # what CEM executes of its last iteration
CEM_ELITE_WEIGHTS = ("exp", "uniform")  # how CEM's elites make the new mean
DEVICE = re.compile(r"auto|cpu|cuda(:\d+)?")  # "auto": CUDA when available



def check_device(value) -> str | None:
    """Why ``value`` is not a device, or None when it is one."""
    if not isinstance(value, str) or not DEVICE.fullmatch(value):
        return f"must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {value!r}"
    return None
