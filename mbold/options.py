"""The allowed values of the study's enumerated settings, in one place: the library's
configs check their fields against them, and the runner checks the parameter files'
values against them before any notebook starts (``PARAMETERS``)."""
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

# notebook parameter -> its allowed values
PARAMETERS = {"cql_gap": CQL_GAPS, "action_join": ACTION_JOINS, "encoder": ENCODERS, "image_range": IMAGE_RANGES,
              "cem_executed": CEM_EXECUTED, "cem_elite_weights": CEM_ELITE_WEIGHTS}


def check(name: str, value) -> str | None:
    """Why ``value`` is not allowed for the parameter ``name``, or None when it is (or
    the parameter is not enumerated)."""
    if name == "device" or name.endswith("_device"):
        if not isinstance(value, str) or not DEVICE.fullmatch(value):
            return f"must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {value!r}"
    elif name in PARAMETERS and value not in PARAMETERS[name]:
        return f"must be one of {list(PARAMETERS[name])}, got {value!r}"
    return None
