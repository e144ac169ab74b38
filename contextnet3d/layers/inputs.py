"""Checks every network makes at its edges: constructor sizes, the input points and
the part-segmentation category. Shared by 3DContextNet and the PointNet baselines, so
each model module imports them from here, not from another model."""

from __future__ import annotations

import numbers
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor


def is_pow2(n: int) -> bool:
    """True for 1, 2, 4, 8, ...: the point counts of a balanced k-d tree."""
    return n >= 1 and (n & (n - 1)) == 0


def check_count(value: Any, name: str, *, minimum: int = 1) -> int:
    """``value`` as an int, or a ValueError saying what ``name`` must be.

    Args:
        value: what the caller passed (a Python or numpy integer; bools, floats and
            anything else are refused, even 3.0, so a typo cannot pass silently).
        name: the argument's name, for the message.
        minimum: smallest accepted value.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(
            f"{name} must be a whole number >= {minimum}, got {value!r} "
            f"({type(value).__name__}); pass an int, e.g. {name}={max(minimum, 1)}"
        )
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_points(
    points: Any,
    in_channels: int,
    min_points: int,
    *,
    model: str,
    dtype: torch.dtype | None = None,
) -> None:
    """Raises ValueError, naming what arrived and the fix, for unusable input.

    Args:
        points: the forward pass's input, expected (B, N, in_channels) channels last.
        in_channels: channels the model was built for.
        min_points: smallest N the model accepts (its largest k-d region).
        model: the model's name, for messages.
        dtype: the model's parameter dtype; the points must match it unless autocast
            is on (None skips the check).
    """
    if not isinstance(points, Tensor):
        raise ValueError(
            f"{model} expects a torch.Tensor of shape (B, N, {in_channels}), got "
            f"{type(points).__module__}.{type(points).__qualname__}; convert a numpy array "
            "with torch.from_numpy(points).float()"
        )
    shape = tuple(points.shape)
    if not points.is_floating_point():
        raise ValueError(
            f"{model} expects floating-point points, got dtype {points.dtype} (shape {shape}); "
            "convert with points.float()"
        )
    if dtype is not None and points.dtype != dtype and not torch.is_autocast_enabled(points.device.type):
        raise ValueError(
            f"{model}'s parameters are {dtype}, got points of dtype {points.dtype} (shape "
            f"{shape}); convert the input with points.to({dtype}) (float64 numpy arrays "
            "become float64 tensors), or the model with model.to(dtype)"
        )
    if points.dim() != 3:
        raise ValueError(
            f"{model} expects points of shape (B, N, C) (channels last), got shape {shape}; "
            "add a batch dimension with points.unsqueeze(0) or move channels last with "
            "points.transpose(1, 2)"
        )
    b, n, c = shape
    if c != in_channels:
        raise ValueError(
            f"{model} was built for {in_channels} channels per point, got shape {shape} "
            f"(C = {c}); pass tensors (B, N, {in_channels}) or build the model with "
            f"in_channels={c}"
        )
    if b == 0:
        raise ValueError(
            f"{model} got an empty batch, shape {shape} (B = 0); pass at least one cloud "
            "(skip empty batches before calling the model)"
        )
    if n == 0:
        raise ValueError(
            f"{model} got clouds without points, shape {shape} (N = 0); each cloud needs "
            f"N = 2^D >= {min_points} points: resample it (contextnet3d.resample) and put "
            "it in k-d order (contextnet3d.kd_order)"
        )
    if not is_pow2(n):
        lo = 1 << (n.bit_length() - 1)
        hint = f"{lo} or {lo * 2}" if lo >= min_points else f"{max(min_points, lo * 2)}"
        raise ValueError(
            f"{model} needs N = 2^D points per cloud (a balanced k-d tree), got shape "
            f"{shape} (N = {n}); resample each cloud to {hint} points "
            "(contextnet3d.resample) and put them in k-d order (contextnet3d.kd_order)"
        )
    if n < min_points:
        raise ValueError(
            f"{model} needs at least {min_points} points per cloud (its largest k-d "
            f"region), got shape {shape} (N = {n}); resample to N >= {min_points} or "
            "choose smaller receptive_fields / aggregation_node_sizes"
        )


def category_one_hot(category: Tensor | None, points: Tensor, num_categories: int) -> Tensor:
    """The (B, 1, K) one-hot object category that part segmentation networks take
    beside their features, after checking ``category`` is (B,) int64 in [0, K).

    Args:
        category: (B,) int64 object category per cloud.
        points: the model's input (B, N, C); gives B and the output dtype.
        num_categories: K.
    """
    k = num_categories
    b = points.shape[0]
    if category is None or category.shape != (b,) or category.dtype != torch.int64:
        got = None if category is None else (tuple(category.shape), category.dtype)
        raise ValueError(
            f"part segmentation needs category, an int64 tensor of shape ({b},) with "
            f"values in [0, {k}), got {got}"
        )
    if not torch.compiler.is_compiling() and bool(((category < 0) | (category >= k)).any()):
        raise ValueError(
            f"category values must lie in [0, {k}) (num_categories), got "
            f"min {int(category.min())}, max {int(category.max())}"
        )
    return F.one_hot(category, k).to(points.dtype).unsqueeze(1)  # (B, 1, K)
