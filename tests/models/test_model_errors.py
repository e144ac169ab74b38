"""Unusable input fails early with a ValueError naming the shape and the fix."""

from __future__ import annotations

from pathlib import Path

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


@pytest.mark.parametrize("name", ["tiny_cls", "pointnet_cls", "pointnet_partseg", "pointnet_semseg"])
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"num_classes": 0}, r"num_classes must be >= 1, got 0"),
        ({"num_classes": -3}, r"num_classes must be >= 1, got -3"),
        ({"num_classes": 2.5}, r"num_classes must be a whole number >= 1, got 2.5 \(float\)"),
        ({"num_classes": True}, r"num_classes must be a whole number >= 1, got True \(bool\)"),
        ({"num_classes": 3, "in_channels": 0}, r"in_channels must be >= 1, got 0"),
        ({"num_classes": 3, "in_channels": 3.0}, r"in_channels must be a whole number >= 1, got 3.0"),
    ],
)
def test_bad_sizes_for_build_model_are_a_precise_value_error(name, kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        build_model(name, **kwargs)


def test_in_channels_is_taken_as_given_not_replaced_by_the_default() -> None:
    model = build_model("pointnet_cls", num_classes=3, in_channels=1)
    assert model.in_channels == 1
    assert model(torch.randn(2, 8, 1)).shape == (2, 3)


def test_numpy_integers_are_accepted_as_sizes() -> None:
    import numpy as np

    model = build_model("tiny_cls", num_classes=np.int64(4), in_channels=np.int32(3))
    assert model.eval()(torch.randn(1, 16, 3)).shape == (1, 4)


@pytest.mark.parametrize("name", ["tiny_cls", "pointnet_cls"])
def test_an_empty_batch_or_empty_clouds_say_so(name: str) -> None:
    model = build_model(name, num_classes=4)
    with pytest.raises(ValueError, match=r"empty batch, shape \(0, 64, 3\) \(B = 0\); pass at least one cloud"):
        model(torch.randn(0, 64, 3))
    with pytest.raises(ValueError, match=r"clouds without points, shape \(2, 0, 3\) \(N = 0\).*resample"):
        model(torch.randn(2, 0, 3))


def test_n_below_the_smallest_tree_suggests_a_size_the_model_takes(cls: torch.nn.Module) -> None:
    # N = 6: the powers of two around it (4, 8) are both below the 16 points the
    # model needs, so the hint is 16, not "4 or 8".
    with pytest.raises(ValueError, match=r"\(N = 6\); resample each cloud to 16 points"):
        cls(torch.randn(2, 6, 3))


@pytest.mark.parametrize("name", ["tiny_cls", "pointnet_cls", "pointnet_semseg"])
def test_float64_and_numpy_input_say_how_to_convert(name: str) -> None:
    import numpy as np

    model = build_model(name, num_classes=4)
    c = 9 if name == "pointnet_semseg" else 3
    with pytest.raises(ValueError, match=r"parameters are torch.float32, got points of dtype torch.float64.*points.to\(torch.float32\)"):
        model(torch.randn(2, 64, c, dtype=torch.float64))
    with pytest.raises(ValueError, match=r"expects a torch.Tensor of shape \(B, N, \d\), got numpy.ndarray.*torch.from_numpy"):
        model(np.zeros((2, 64, c)))
    with pytest.raises(ValueError, match=r"floating-point points, got dtype torch.int64"):
        model(torch.zeros(2, 64, c, dtype=torch.int64))


def test_a_float64_model_takes_float64_points() -> None:
    model = build_model("tiny_cls", num_classes=4).double().eval()
    assert model(torch.randn(1, 16, 3, dtype=torch.float64)).dtype == torch.float64


def test_shared_input_checks_live_in_layers_and_stay_importable_from_models() -> None:
    from contextnet3d.layers import inputs
    from contextnet3d.models import contextnet, pointnet

    assert contextnet.check_points is inputs.check_points is pointnet.check_points
    assert contextnet.category_one_hot is inputs.category_one_hot
    assert "models.contextnet" not in Path(pointnet.__file__).read_text()
