"""Choosing the device and the autocast precision of a run.

``precision=auto`` takes bf16 on CUDA devices that support it and fp16 on older
ones; on a CPU it takes bf16 only with AMX (``amx_bf16``), the bfloat16 matrix units
that make it faster: with only AVX-512 BF16 or none, PyTorch's bf16 matmuls on the
CPU are no faster than fp32 (or slower), so auto stays in fp32 there.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import torch


def cpu_flags() -> set[str]:
    """The CPU feature flags the kernel reports (empty where /proc/cpuinfo is absent)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def resolve_device(name: str, local_rank: int = 0) -> torch.device:
    if name == "auto":
        return torch.device(f"cuda:{local_rank}") if torch.cuda.is_available() else torch.device("cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"run.device={name!r} but this machine has no CUDA device; use run.device=cpu")
    return device


def resolve_precision(name: str, device: torch.device) -> str:
    """``fp32``, ``bf16`` or ``fp16`` for ``run.precision=name`` on ``device``."""
    if name == "auto":
        if device.type == "cuda":
            return "bf16" if torch.cuda.is_bf16_supported() else "fp16"
        return "bf16" if "amx_bf16" in cpu_flags() else "fp32"
    if name == "fp16" and device.type != "cuda":
        raise ValueError("run.precision=fp16 needs a CUDA device; on a CPU use bf16 or fp32")
    return name


@contextlib.contextmanager
def autocast(precision: str, device: torch.device) -> Iterator[None]:
    if precision == "fp32":
        yield
        return
    dtype = torch.bfloat16 if precision == "bf16" else torch.float16
    with torch.autocast(device_type=device.type, dtype=dtype):
        yield
