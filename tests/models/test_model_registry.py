"""Every registered model runs forward and backward, with the documented output shapes."""

from __future__ import annotations

import itertools

import pytest
import torch

from contextnet3d.models import ContextNet3D, build_model, list_models, model_config

from .model_helpers import inputs

ALL = list_models()
TINY = ["tiny_cls", "tiny_semseg", "tiny_partseg"]
NUM_CLASSES = {"cls": 40, "semseg": 13, "partseg": 50}


def test_registry_names_the_issue_presets() -> None:
    for name in ["paper_cls", "paper_partseg", "paper_semseg", "tiny_cls", "tiny_partseg",
                 "tiny_semseg", "pointnet_cls", "pointnet_semseg", "pointnet_partseg", "kd_baseline_cls",
                 "kd_baseline_semseg", "kd_baseline_partseg"]:
        assert name in ALL


def _check_forward_backward(model: torch.nn.Module, batch: int = 2, n: int | None = None) -> torch.Tensor:
    x = inputs(model, batch, n)
    out = model(**x)
    assert torch.isfinite(out).all()
    out.square().mean().backward()
    for name, p in model.named_parameters():
        assert p.grad is not None, f"{name} got no gradient"
        assert torch.isfinite(p.grad).all(), f"{name} has a non-finite gradient"
    return out


@pytest.mark.parametrize("name", ALL)
def test_every_model_forward_backward_shapes(name: str) -> None:
    torch.manual_seed(0)
    task = "cls" if name.endswith("cls") else "partseg" if name.endswith("partseg") else "semseg"
    model = build_model(name, num_classes=NUM_CLASSES[task])
    out = _check_forward_backward(model)
    n = inputs(model)["points"].shape[1]
    expected = (2, NUM_CLASSES[task]) if task == "cls" else (2, n, NUM_CLASSES[task])
    assert tuple(out.shape) == expected


@pytest.mark.parametrize("name", TINY)
@pytest.mark.parametrize(
    "local_cues,global_cues,progressive", list(itertools.product([False, True], repeat=3))
)
def test_every_ablation_switch_forward_backward(
    name: str, local_cues: bool, global_cues: bool, progressive: bool
) -> None:
    torch.manual_seed(0)
    model = build_model(
        name, num_classes=5, local_cues=local_cues, global_cues=global_cues, progressive=progressive
    )
    assert isinstance(model, ContextNet3D)
    assert all((lv.recalibration is not None) == local_cues for lv in model.levels)
    assert all((lv.non_local is not None) == global_cues for lv in model.levels)
    _check_forward_backward(model)


@pytest.mark.parametrize("gate", ["se", "linear", "identity"])
def test_gate_forms_forward_backward(gate: str) -> None:
    _check_forward_backward(build_model("tiny_semseg", num_classes=5, gate=gate))


def test_in_channels_and_num_categories_reach_the_network() -> None:
    model = build_model("tiny_partseg", num_classes=7, in_channels=6, num_categories=4)
    x = {"points": torch.randn(3, 64, 6), "category": torch.tensor([0, 3, 1])}
    assert model(**x).shape == (3, 64, 7)


def test_kd_baseline_is_paper_sizes_with_all_components_off() -> None:
    cfg = model_config("kd_baseline_semseg", num_classes=13)
    paper = model_config("paper_semseg", num_classes=13)
    assert (cfg.local_cues, cfg.global_cues, cfg.progressive) == (False, False, False)
    assert cfg.replace(local_cues=True, global_cues=True, progressive=True) == paper


def test_progressive_off_aggregates_once_over_the_cloud() -> None:
    assert model_config("paper_cls", num_classes=40).resolved_node_sizes() == (32, 64, 0)
    assert model_config("paper_semseg", num_classes=13).resolved_node_sizes() == (32, 128, 512)
    off = model_config("paper_cls", num_classes=40, progressive=False)
    assert off.resolved_node_sizes() == (1, 1, 0)


def test_partseg_without_fc_layers_feeds_the_category_to_the_classifier() -> None:
    model = build_model("tiny_partseg", num_classes=7, fc_widths=())
    x = {"points": torch.randn(2, 64, 3), "category": torch.tensor([0, 5])}
    out = model(**x)
    assert out.shape == (2, 64, 7)
    other = model(x["points"], torch.tensor([1, 5]))
    assert not torch.allclose(out[0], other[0]) and torch.allclose(out[1], other[1])
