"""Parameter counts computed by hand from the paper's sizes (section 3.4)."""

from __future__ import annotations

from contextnet3d.layers import DenseLevelMLP, NonLocalRegions, RegionRecalibration, TreeLinear
from contextnet3d.models import build_model


def dense_level(c_in: int, widths: tuple[int, ...]) -> int:
    """Layer k: Linear(c_in + w_1 + ... + w_{k-1} -> w_k) without bias, BatchNorm (2 w_k)."""
    total, c = 0, c_in
    for w in widths:
        total += c * w + 2 * w
        c += w
    return total


def test_dense_level_first_paper_level_by_hand() -> None:
    # (64, 64, 128, 128) on xyz: 3*64 + 67*64 + 131*128 + 259*128 weights, 2*384 BN.
    expected = 3 * 64 + 67 * 64 + 131 * 128 + 259 * 128 + 2 * (64 + 64 + 128 + 128)
    assert expected == 55_168
    mlp = DenseLevelMLP([3], (64, 64, 128, 128))
    assert sum(p.numel() for p in mlp.parameters()) == expected
    assert mlp.layer_weight(3).shape == (128, 259)


def test_non_local_and_gate_by_hand() -> None:
    # theta: 128 -> 64 plain linear (weights + bias); H: 128 -> 128 + BatchNorm.
    nl = NonLocalRegions(128, (64,), (128,))
    assert sum(p.numel() for p in nl.parameters()) == 128 * 64 + 64 + 128 * 128 + 2 * 128
    # SE gate, reduction 16: 128 -> 8 -> 128 with biases.
    se = RegionRecalibration(128, "se", 16)
    assert sum(p.numel() for p in se.parameters()) == 128 * 8 + 8 + 8 * 128 + 128
    assert sum(p.numel() for p in RegionRecalibration(128, "identity").parameters()) == 0


def test_tree_linear_is_one_linear_over_the_concatenation() -> None:
    layer = TreeLinear([5, 7, 2], 11)
    assert sum(p.numel() for p in layer.parameters()) == 14 * 11 + 2 * 11
    assert layer.weight.shape == (11, 14)


def paper_cls_by_hand(num_classes: int = 40) -> int:
    total = 0
    c_parts = 3  # level 1 reads xyz
    for c in (128, 256, 512):
        widths = (64, 64, c, c)
        total += dense_level(c_parts, widths)
        hidden = max(c // 16, 4)
        total += c * hidden + hidden + hidden * c + c  # eq. 2 gate (SE)
        total += c * (c // 2) + c // 2  # theta = phi: C -> C/2 (64, 128, 256)
        total += c * c + 2 * c  # H: C -> C (128, 256, 512)
        c_parts = 3 * c  # the next level reads the point feature, g(Y) and z, C each
    c = c_parts
    for w in (1024, 512, 256, 256, 256):  # aggregation (1024)-(512)-(256), FC 256, FC 256
        total += c * w + 2 * w
        c = w
    return total + c * num_classes + num_classes


def test_paper_cls_parameter_count_by_hand() -> None:
    model = build_model("paper_cls", num_classes=40)
    n = sum(p.numel() for p in model.parameters())
    assert n == paper_cls_by_hand(40)
    # The paper's table gives 56.8 MB; 4.66 M float32 parameters are 18.6 MB, and three
    # copies (weights + Adam's two moments, as a TensorFlow checkpoint stores) 55.9 MB.
    assert 4.5e6 < n < 4.8e6


def test_paper_segmentation_hourglass_by_hand() -> None:
    model = build_model("paper_semseg", num_classes=13)
    enc = model.aggregation.encoder
    dec = model.aggregation.decoder
    assert [layer.out_features for layer in enc] == [1024, 512, 256]
    assert [layer.out_features for layer in dec] == [256, 512, 1024]
    # decoder inputs: deeper output + the matching encoder output (skip connection)
    assert [layer.in_channels for layer in dec] == [(256, 256), (256, 512), (512, 1024)]
    assert enc[0].in_channels == (512, 512, 512)  # y~, g(Y), z of level 3
    part = build_model("paper_partseg", num_classes=50)
    assert part.fcs[0].in_channels == (1024, 16)  # one-hot category beside the features
    # partseg vs semseg: xyz instead of 9 channels into the 4 level-1 layers, the
    # one-hot into FC 1, 50 instead of 13 classes.
    delta = (3 - 9) * (64 + 64 + 128 + 128) + 16 * 256 + (50 - 13) * (256 + 1)
    n_part = sum(p.numel() for p in part.parameters())
    assert n_part - sum(p.numel() for p in model.parameters()) == delta


def test_pointnet_part_segmentation_by_hand() -> None:
    # Shared MLP 3 -> 64 -> 128 -> 128 -> 512 -> 2048, each Linear without bias and a
    # BatchNorm (2 per channel).
    widths = [64, 128, 128, 512, 2048]
    point = sum(c_in * w + 2 * w for c_in, w in zip([3, *widths[:-1]], widths))
    # Segmentation MLP: the five skips (2880) + global 2048 + one-hot 16 = 4944 -> 256,
    # then 256 -> 256 -> 128, each with BatchNorm; classifier 128 -> 50 with a bias.
    seg = (4944 * 256 + 2 * 256) + (256 * 256 + 2 * 256) + (256 * 128 + 2 * 128)
    classifier = 128 * 50 + 50
    model = build_model("pointnet_partseg", num_classes=50)
    assert sum(q.numel() for q in model.parameters()) == point + seg + classifier == 2_516_338
