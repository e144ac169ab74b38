"""``build_model``: every network of the package by name."""

from __future__ import annotations

import dataclasses
from typing import Any

from torch import nn

from contextnet3d.layers.inputs import check_count
from contextnet3d.models.config import PRESETS, ContextNetConfig
from contextnet3d.models.contextnet import ContextNet3D
from contextnet3d.models.pointnet import PointNetCls, PointNetPartSeg, PointNetSemSeg

_POINTNET: dict[str, tuple[type[nn.Module], int]] = {
    "pointnet_cls": (PointNetCls, 3),
    "pointnet_semseg": (PointNetSemSeg, 9),
    "pointnet_partseg": (PointNetPartSeg, 3),
}


def list_models() -> list[str]:
    """Names accepted by ``build_model``."""
    return [*PRESETS, *_POINTNET]


def model_config(
    preset: str,
    *,
    num_classes: int,
    in_channels: int | None = None,
    num_categories: int = 16,
    **overrides: Any,
) -> ContextNetConfig:
    """The resolved ``ContextNetConfig`` of a 3DContextNet preset with overrides."""
    if preset not in PRESETS:
        raise ValueError(f"unknown 3DContextNet preset {preset!r}; choose one of {sorted(PRESETS)}")
    num_classes = check_count(num_classes, "num_classes")
    if in_channels is not None:
        in_channels = check_count(in_channels, "in_channels")
    fields = {f.name for f in dataclasses.fields(ContextNetConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f"unknown config fields {unknown}; ContextNetConfig has {sorted(fields)}")
    values = {**PRESETS[preset], "num_classes": num_classes, "num_categories": num_categories}
    if in_channels is not None:
        values["in_channels"] = in_channels
    values.update(overrides)
    return ContextNetConfig(**values)


def build_model(
    preset: str,
    *,
    num_classes: int,
    in_channels: int | None = None,
    num_categories: int = 16,
    **overrides: Any,
) -> nn.Module:
    """Builds a network by name.

    Args:
        preset: one of ``list_models()``: ``paper_cls``, ``paper_partseg``,
            ``paper_semseg`` (the paper's sizes), ``tiny_*`` (narrow, for CPU runs and
            tests), ``kd_baseline_*`` (the ablation's "baseline with k-d tree guided":
            local_cues, global_cues and progressive off), ``pointnet_cls``,
            ``pointnet_semseg``, ``pointnet_partseg`` (vanilla PointNet, no T-Nets).
        num_classes: output classes, an int >= 1.
        in_channels: channels per point, an int >= 1; None takes the preset's (3, or 9
            for semseg).
        num_categories: object categories for part segmentation (3DContextNet and
            PointNet alike).
        **overrides: any ``ContextNetConfig`` field (e.g. ``local_cues=False``), or for
            PointNet its constructor arguments.
    """
    if preset in _POINTNET:
        cls, default_channels = _POINTNET[preset]
        if cls is PointNetPartSeg:
            overrides = {"num_categories": num_categories, **overrides}
        channels = default_channels if in_channels is None else in_channels
        return cls(num_classes, channels, **overrides)
    return ContextNet3D(
        model_config(
            preset,
            num_classes=num_classes,
            in_channels=in_channels,
            num_categories=num_categories,
            **overrides,
        )
    )
