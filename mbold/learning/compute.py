"""What a learner computes on and in what precision: the device and the compute path.

The device is the run context's (``mbold.core.context``; ``"auto"``: CUDA when there
is a GPU, else the CPU). A learner's ``precision`` setting is ``"float32"``,
``"bfloat16"`` (torch's autocast) or ``"auto"``: bfloat16 where the hardware computes
it natively (``fast_dtype``), float32 elsewhere and wherever ``MBOLD_FLOAT32_AVX2`` is
set. Which of the two a machine computes in is its compute path: a model's cache
key and a record's goals are told apart by it.
"""
from __future__ import annotations

import torch

import mbold
from mbold.core import context, settings


def device(name: str | None = None) -> torch.device:
    """The torch device ``name`` (default: the run's, ``mbold.core.context``);
    ``auto``: CUDA when there is a GPU, else the CPU."""
    name = name or context.current().device
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


PRECISIONS = settings.PRECISIONS


def fast_dtype(device: torch.device) -> torch.dtype:
    """bfloat16 where the hardware computes it natively (CUDA GPUs with bf16, CPUs with
    AVX-512 BF16 or AMX), float32 elsewhere and wherever ``MBOLD_FLOAT32_AVX2`` is set."""
    if mbold.FLOAT32_AVX2:
        return torch.float32
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float32
    return torch.bfloat16 if native_cpu_bfloat16() else torch.float32


def native_cpu_bfloat16() -> bool:
    """Whether this CPU computes bfloat16 natively (AVX-512 BF16 or AMX)."""
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def resolve(precision: str, device) -> str:
    """The precision a learner configured with ``precision`` computes in on ``device``:
    ``"auto"`` becomes ``"bfloat16"`` where the hardware has it natively
    (``fast_dtype``), else ``"float32"``."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "auto":
        return "bfloat16" if fast_dtype(torch.device(device)) == torch.bfloat16 else "float32"
    return precision


def autocast(precision: str, device: torch.device):
    """The context a learner's forward pass runs in: ``"float32"`` as written,
    ``"bfloat16"`` under torch's autocast (matrix products and convolutions in
    bfloat16, reductions and the weights themselves in float32), ``"auto"`` as
    ``resolve`` says. The backward pass follows the forward's dtypes; call it
    outside the context."""
    device = torch.device(device)
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=resolve(precision, device) == "bfloat16")
