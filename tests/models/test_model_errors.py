"""Unusable input fails early with a ValueError naming the shape and the fix."""

from __future__ import annotations

import pytest
import torch

from contextnet3d.models import ContextNetConfig, build_model


@pytest.fixture
def cls() -> torch.nn.Module:
    return build_model("tiny_cls", num_classes=4)


def test_n_not_a_power_of_two(cls: torch.nn.Module) -> None:
    with pytest.raises(ValueError, match=r"2\^D.*\(2, 100, 3\).*resample each cloud to 64 or 128"):
        cls(torch.randn(2, 100, 3))


def test_n_smaller_than_the_largest_receptive_field(cls: torch.nn.Module) -> None:
    with pytest.raises(ValueError, match=r"at least 16 points.*\(2, 8, 3\)"):
        cls(torch.randn(2, 8, 3))
    seg = build_model("paper_semseg", num_classes=13)
    with pytest.raises(ValueError, match=r"at least 512 points.*\(1, 256, 9\)"):
        seg(torch.randn(1, 256, 9))


def test_wrong_channel_count(cls: torch.nn.Module) -> None:
    with pytest.raises(ValueError, match=r"built for 3 channels.*\(2, 64, 9\).*in_channels=9"):
        cls(torch.randn(2, 64, 9))


def test_channels_first_or_unbatched(cls: torch.nn.Module) -> None:
    with pytest.raises(ValueError, match=r"\(B, N, C\).*\(64, 3\)"):
        cls(torch.randn(64, 3))
    with pytest.raises(ValueError, match=r"built for 3 channels.*\(2, 3, 64\)"):
        cls(torch.randn(2, 3, 64))


def test_part_segmentation_category() -> None:
    model = build_model("tiny_partseg", num_classes=50)
    x = torch.randn(2, 64, 3)
    with pytest.raises(ValueError, match="needs category"):
        model(x)
    with pytest.raises(ValueError, match="needs category"):
        model(x, torch.tensor([1.0, 2.0]))
    with pytest.raises(ValueError, match=r"\[0, 16\)"):
        model(x, torch.tensor([0, 16]))
    with pytest.raises(ValueError, match="only used by part segmentation"):
        build_model("tiny_cls", num_classes=4)(torch.randn(2, 64, 3), torch.tensor([0, 1]))


def test_pointnet_checks_too() -> None:
    with pytest.raises(ValueError, match=r"built for 9 channels"):
        build_model("pointnet_semseg", num_classes=13)(torch.randn(1, 64, 3))
    partseg = build_model("pointnet_partseg", num_classes=50)
    with pytest.raises(ValueError, match=r"part segmentation needs category"):
        partseg(torch.randn(2, 64, 3))
    with pytest.raises(ValueError, match=r"category values must lie in \[0, 16\)"):
        partseg(torch.randn(2, 64, 3), torch.tensor([0, 16]))


def test_bad_names_and_configs() -> None:
    with pytest.raises(ValueError, match="unknown 3DContextNet preset"):
        build_model("paper_clss", num_classes=4)
    with pytest.raises(ValueError, match=r"unknown config fields \['local_cue'\]"):
        build_model("tiny_cls", num_classes=4, local_cue=False)
    with pytest.raises(ValueError, match="powers of two"):
        ContextNetConfig(receptive_fields=(32, 48, 128))
    with pytest.raises(ValueError, match="increase"):
        ContextNetConfig(receptive_fields=(64, 32, 128))
    with pytest.raises(ValueError, match="one non-empty tuple"):
        ContextNetConfig(level_widths=((64,), (64,)))
    with pytest.raises(ValueError, match="gate must be"):
        build_model("tiny_cls", num_classes=4, gate="tanh")
