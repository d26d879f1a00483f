"""A method's settings are one config dataclass, and the dataclass checks them.

Each config (``CEMConfig``, ``QConfig``, ...) declares a field's range with its
default (``count``, ``natural``, ``positive``, ``unit``, ``one_of``: dataclass field
metadata) and calls ``check`` from ``__post_init__``: every field against its declared
type and its range, the enumerated ones against the allowed values below. ``build`` makes a config from a
parameter file's mapping: it names an unknown key, turns YAML lists into tuples and
resolves a value given per task (``{reach: 3.0, push: 3.0, door: 10.0}``) to the
run's task. Every error is one line naming the config and the field.
"""
from __future__ import annotations

import re
import types
import typing
from dataclasses import asdict, field, fields

from mbold.core.tasks import TASKS

# the allowed values of the enumerated settings
CQL_GAPS = ("release", "density")  # A.1's CQL gap: the release's logsumexp - log N, or CQL(H)'s
ACTION_JOINS = ("fc1", "features")  # where the action enters the critic
ENCODERS = ("appendix", "release")  # the image encoder's variant
IMAGE_RANGES = ("symmetric", "unit")  # images in [-1, 1] or [0, 1]
PRECISIONS = ("auto", "float32", "bfloat16")  # a learner's forward pass (mbold.learning.compute.autocast)
CEM_EXECUTED = ("best", "mean")  # what CEM executes of its last iteration
CEM_ELITE_WEIGHTS = ("exp", "uniform")  # how CEM's elites make the new mean
DEVICE = re.compile(r"auto|cpu|cuda(:\d+)?")  # "auto": CUDA when available


def count(default, at_least: int = 1):
    """A field holding an integer of at least ``at_least`` (a count), ``default`` by default."""
    return field(default=default, metadata={"range": (f"at least {at_least}", lambda v: v >= at_least)})


def natural(default):
    """A field holding a number of at least 0."""
    return count(default, at_least=0)


def positive(default):
    """A field holding a number above 0."""
    return field(default=default, metadata={"range": ("positive", lambda v: v > 0)})


def unit(default):
    """A field holding a number in (0, 1]."""
    return field(default=default, metadata={"range": ("in (0, 1]", lambda v: 0 < v <= 1)})


def one_of(choices, default):
    """A field holding one of ``choices``."""
    return field(default=default, metadata={"choices": tuple(choices)})


def unkeyed(default):
    """A field that says how a result is made or kept, not what it is: left out of the cache
    keys of what is made with the config (``keyed``)."""
    return field(default=default, metadata={"unkeyed": True})


def keyed(cfg) -> dict:
    """``asdict(cfg)`` without its ``unkeyed`` fields: what a cache key of its results holds."""
    values = asdict(cfg)
    return {f.name: values[f.name] for f in fields(cfg) if not f.metadata.get("unkeyed")}


def check(obj) -> None:
    """Raise ValueError naming ``obj``'s first field of the wrong type, then its first out
    of the range its field declares (``count``, ``one_of``, ...); a None value has no range.
    A list where the field holds a tuple is taken as that tuple (a config made again from
    a record, ``QConfig(**record["config"])``, gets its tuples back as JSON lists)."""
    name = type(obj).__name__
    hints = typing.get_type_hints(type(obj))
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, list) and _is((), hints[f.name]):  # a tuple as a record's JSON gives it back
            value = tuple(value)
            object.__setattr__(obj, f.name, value)
        if not _is(value, hints[f.name]):
            raise ValueError(f"{name}.{f.name} must be {_describe(hints[f.name])}, got {value!r}")
    for f in fields(obj):
        value = getattr(obj, f.name)
        if "range" in f.metadata and value is not None and not f.metadata["range"][1](value):
            raise ValueError(f"{name}.{f.name} must be {f.metadata['range'][0]}, got {value!r}")
        if "choices" in f.metadata and value not in f.metadata["choices"]:
            raise ValueError(f"{name}.{f.name} must be one of {list(f.metadata['choices'])}, got {value!r}")


def build(cls, values: dict | None = None, task: str | None = None):
    """``cls(**values)`` for a mapping read from a parameter file."""
    values = dict(values or {})
    hints = typing.get_type_hints(cls)
    known = [f.name for f in fields(cls) if f.init]
    for key, value in values.items():
        if key not in known:
            raise ValueError(f"{cls.__name__} has no setting {key!r}; its settings are {known}")
        if isinstance(value, dict) and hints[key] is not dict:
            values[key] = value = _of_task(cls, key, value, task)
        if isinstance(value, list) and _is((), hints[key]):
            values[key] = tuple(value)
    return cls(**values)


def names(cls) -> list[str]:
    return [f.name for f in fields(cls) if f.init]


def _of_task(cls, key: str, value: dict, task: str | None):
    wrong = [k for k in value if k not in TASKS]
    if wrong:
        raise ValueError(f"{cls.__name__}.{key} holds a value per task: {wrong[0]!r} is not one of {list(TASKS)}")
    if task is None:
        raise ValueError(f"{cls.__name__}.{key} holds a value per task, but the run has no task")
    if task not in value:
        raise ValueError(f"{cls.__name__}.{key} holds a value per task, but none for {task!r}")
    return value[task]


def _is(value, hint) -> bool:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return any(_is(value, h) for h in typing.get_args(hint))
    hint = typing.get_origin(hint) or hint
    if hint is type(None):
        return value is None
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is typing.Any:
        return True
    return isinstance(value, hint)


def _describe(hint) -> str:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return " or ".join(_describe(h) for h in typing.get_args(hint))
    hint = typing.get_origin(hint) or hint
    return {type(None): "None", int: "an integer", float: "a number", bool: "true or false", str: "a string",
            tuple: "a list", dict: "a mapping"}.get(hint, getattr(hint, "__name__", str(hint)))


def check_device(value) -> str | None:
    """Why ``value`` is not a device, or None when it is one."""
    if not isinstance(value, str) or not DEVICE.fullmatch(value):
        return f"must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {value!r}"
    return None
