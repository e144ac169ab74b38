"""The building blocks against explicit definitions, and their gradients by gradcheck."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from contextnet3d.layers import (
    DenseLevelMLP,
    NonLocalRegions,
    RegionRecalibration,
    TreeLinear,
    broadcast_add_,
    tree_max_pool,
)

from .model_helpers import randomize_batch_norm


def test_tree_max_pool_is_the_max_over_each_aligned_run() -> None:
    x = torch.randn(2, 16, 3)
    pooled = tree_max_pool(x, 4)
    for b in range(2):
        for node in range(4):
            torch.testing.assert_close(pooled[b, node], x[b, 4 * node : 4 * node + 4].max(0).values)
    assert tree_max_pool(x, 1) is x


def test_broadcast_add_adds_each_node_to_its_points() -> None:
    fine, coarse = torch.randn(2, 8, 3), torch.randn(2, 2, 3)
    expected = fine + coarse.repeat_interleave(4, dim=1)
    torch.testing.assert_close(broadcast_add_(fine.clone(), coarse), expected)
    root = torch.randn(2, 1, 3)
    torch.testing.assert_close(broadcast_add_(fine.clone(), root), fine + root)


@pytest.mark.parametrize("training", [True, False])
def test_tree_linear_is_linear_over_the_expanded_concatenation(training: bool) -> None:
    torch.manual_seed(0)
    layer = TreeLinear([3, 5, 2], 7)
    randomize_batch_norm(layer)
    layer.train(training)
    pts, region, root = torch.randn(2, 16, 3), torch.randn(2, 4, 5), torch.randn(2, 1, 2)
    cat = torch.cat(
        [pts, region.repeat_interleave(4, dim=1), root.expand(-1, 16, -1)], dim=-1
    )
    assert layer.norm is not None
    expected = F.relu(
        F.batch_norm(
            (cat @ layer.weight.t()).reshape(-1, 7),
            layer.norm.running_mean.clone(), layer.norm.running_var.clone(),
            layer.norm.weight, layer.norm.bias, training=training, eps=layer.norm.eps,
        )
    ).view(2, 16, 7)
    torch.testing.assert_close(layer([pts, region, root]), expected, rtol=1e-5, atol=1e-5)


def test_tree_linear_gradcheck_through_in_place_accumulation() -> None:
    torch.manual_seed(0)
    layer = TreeLinear([3, 4, 2], 5).double()
    parts = [
        torch.randn(2, 8, 3, dtype=torch.float64, requires_grad=True),
        torch.randn(2, 8, 4, dtype=torch.float64, requires_grad=True),  # same level: addmm_
        torch.randn(2, 2, 2, dtype=torch.float64, requires_grad=True),  # coarse: broadcast
    ]
    assert torch.autograd.gradcheck(lambda a, b, c: layer([a, b, c]), parts)


@pytest.mark.parametrize("training", [True, False])
def test_dense_level_gradcheck_and_layer_weights(training: bool) -> None:
    torch.manual_seed(0)
    mlp = DenseLevelMLP([3, 4], (5, 6, 4)).double()
    randomize_batch_norm(mlp)
    mlp.train(training)
    pts = torch.randn(2, 8, 3, dtype=torch.float64, requires_grad=True)
    region = torch.randn(2, 2, 4, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: mlp([a, b]), (pts, region))
    # Explicit DenseNet recursion with the equivalent per-layer weights.
    mlp.eval()
    feats = [torch.cat([pts, region.repeat_interleave(4, dim=1)], dim=-1)]
    for k, norm in enumerate(mlp.norms):
        x = torch.cat(feats, dim=-1) @ mlp.layer_weight(k).t()
        feats.append(F.relu(norm(x.reshape(-1, x.shape[-1])).view(x.shape)))
    torch.testing.assert_close(mlp([pts, region]), feats[-1])


def test_recalibration_gate_forms() -> None:
    region = torch.randn(2, 4, 32)
    torch.testing.assert_close(RegionRecalibration(32, "identity")(region), torch.sigmoid(region))
    se = RegionRecalibration(32, "se", reduction=16)
    hidden = se.fn[0].out_features  # type: ignore[index]
    assert hidden == 4  # max(32 // 16, 4)
    g = se(region)
    assert g.shape == region.shape and bool(((g > 0) & (g < 1)).all())


def test_non_local_is_a_softmax_over_regions_of_theta_dot_theta() -> None:
    torch.manual_seed(0)
    nl = NonLocalRegions(6, (3,), (6,)).eval()
    randomize_batch_norm(nl)
    x = torch.randn(2, 5, 6)
    theta = nl.theta(x)
    h = nl.value(x)
    for b in range(2):
        g = torch.exp(theta[b] @ theta[b].t())  # eq. 4, theta = phi: symmetric
        torch.testing.assert_close(g, g.t())
        z = (g / g.sum(1, keepdim=True)) @ h[b]  # eq. 3, C(x) = sum_j G
        torch.testing.assert_close(nl(x)[b], z, rtol=1e-5, atol=1e-6)
