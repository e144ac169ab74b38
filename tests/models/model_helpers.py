"""Helpers of the model tests: small inputs and the straightforward reference."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import torch
from torch import Tensor, nn

from contextnet3d.models import ContextNet3D, PointNetPartSeg, build_model

REPO = Path(__file__).resolve().parents[2]


def load_baseline() -> ModuleType:
    """benchmarks/model_baseline.py: the Conv1d + torch.cat version, outside the package."""
    name = "contextnet3d_model_baseline"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / "model_baseline.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def inputs(model: nn.Module, batch: int = 2, n: int | None = None, seed: int = 0) -> dict[str, Tensor]:
    """Random k-d-order-agnostic input for ``model`` with N = its smallest legal size."""
    g = torch.Generator().manual_seed(seed)
    if isinstance(model, ContextNet3D):
        cfg = model.config
        n = n or cfg.min_points
        out = {"points": torch.randn(batch, n, cfg.in_channels, generator=g)}
        if cfg.task == "partseg":
            out["category"] = torch.randint(0, cfg.num_categories, (batch,), generator=g)
        return out
    n = n or 64
    out = {"points": torch.randn(batch, n, model.in_channels, generator=g)}  # type: ignore[arg-type]
    if isinstance(model, PointNetPartSeg):
        out["category"] = torch.randint(0, model.num_categories, (batch,), generator=g)
    return out


def randomize_batch_norm(model: nn.Module, seed: int = 0) -> None:
    """Non-trivial BatchNorm statistics and affine parameters, so folding is exercised."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, nn.BatchNorm1d):
                assert m.running_mean is not None and m.running_var is not None
                m.running_mean.copy_(torch.rand(m.num_features, generator=g) * 0.4 - 0.2)
                m.running_var.copy_(torch.rand(m.num_features, generator=g) + 0.5)
                m.weight.copy_(torch.rand(m.num_features, generator=g) + 0.5)
                m.bias.copy_(torch.rand(m.num_features, generator=g) * 0.2 - 0.1)


def eval_model(name: str, num_classes: int = 5, seed: int = 0) -> nn.Module:
    """``build_model(name)`` seeded, with random BatchNorm statistics, in eval mode."""
    torch.manual_seed(seed)
    model = build_model(name, num_classes=num_classes)
    randomize_batch_norm(model, seed)
    return model.eval()
