"""The fast model computes exactly the straightforward Conv1d + torch.cat network.

benchmarks/model_baseline.py writes the paper's text out literally (channels first,
every dense and per-level join a torch.cat, region features expanded to every point,
BatchNorm unfolded). Loaded with the same weights it must give the same outputs: in
eval mode (where the fast model folds BatchNorm) and in train mode (batch statistics;
compared in float64 because train-mode BatchNorm on a small batch amplifies rounding).
"""

from __future__ import annotations

import itertools
from types import ModuleType

import pytest
import torch

from contextnet3d.models import ContextNet3D, build_model

from .model_helpers import inputs, randomize_batch_norm

SWITCHES = list(itertools.product([False, True], repeat=3))


def _pair(baseline: ModuleType, name: str, **overrides: object) -> tuple[ContextNet3D, torch.nn.Module]:
    torch.manual_seed(0)
    model = build_model(name, num_classes=6, **overrides)
    assert isinstance(model, ContextNet3D)
    randomize_batch_norm(model)
    reference = baseline.StraightContextNet(model.config).load_from(model)
    return model, reference


def _compare_eval(model: ContextNet3D, reference: torch.nn.Module, n: int | None = None) -> None:
    x = inputs(model, batch=3, n=n)
    model.eval()
    reference.eval()
    with torch.no_grad():
        fast, slow = model(**x), reference(**x)
    assert fast.shape == slow.shape
    torch.testing.assert_close(fast, slow, rtol=1e-5, atol=1e-5)


def _compare_train(model: ContextNet3D, reference: torch.nn.Module) -> None:
    model.double().train()
    reference.double().train()
    model.dropout.p = reference.dropout.p = 0.0  # type: ignore[union-attr]
    x = {k: (v.double() if v.is_floating_point() else v) for k, v in inputs(model, batch=3).items()}
    fast, slow = model(**x), reference(**x)
    torch.testing.assert_close(fast, slow, rtol=1e-9, atol=1e-9)
    # Same function, so the same gradients for the shared first-layer weights.
    fast.sum().backward()
    slow.sum().backward()
    g_fast = model.levels[0].mlp.source_weights[0].grad
    g_slow = reference.levels[0].layers[0].conv.weight.grad[:, :, 0]  # type: ignore[index]
    assert g_fast is not None
    cin = model.config.in_channels
    # Gradients pass through train-mode BatchNorm over a few region vectors (the
    # non-local MLPs), which amplifies float64 rounding; compare relative to the scale.
    scale = float(g_slow.abs().max())
    torch.testing.assert_close(
        g_fast[: model.config.level_widths[0][0], :cin], g_slow, rtol=1e-6, atol=1e-6 * scale
    )


@pytest.mark.parametrize("name", ["tiny_cls", "tiny_semseg", "tiny_partseg"])
@pytest.mark.parametrize("local_cues,global_cues,progressive", SWITCHES)
def test_fast_equals_straightforward_eval(
    baseline: ModuleType, name: str, local_cues: bool, global_cues: bool, progressive: bool
) -> None:
    model, reference = _pair(
        baseline, name, local_cues=local_cues, global_cues=global_cues, progressive=progressive
    )
    _compare_eval(model, reference, n=2 * model.config.min_points)


@pytest.mark.parametrize("name", ["tiny_cls", "tiny_semseg", "tiny_partseg"])
def test_fast_equals_straightforward_train_float64(baseline: ModuleType, name: str) -> None:
    _compare_train(*_pair(baseline, name))


@pytest.mark.parametrize(
    "overrides",
    [
        {"gate": "linear"},
        {"gate": "identity"},
        {"attention_scale": True},
        {"pass_region_representation": False},
        {"aggregation_node_sizes": (8, 8, 0)},
    ],
)
def test_fast_equals_straightforward_config_options(baseline: ModuleType, overrides: dict) -> None:
    model, reference = _pair(baseline, "tiny_cls", **overrides)
    _compare_eval(model, reference)


@pytest.mark.parametrize("name", ["paper_cls", "paper_semseg", "paper_partseg"])
def test_fast_equals_straightforward_paper_sizes(baseline: ModuleType, name: str) -> None:
    model, reference = _pair(baseline, name)
    _compare_eval(model, reference)
