"""The output depends on the cloud, not on the order its points arrive in."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from contextnet3d import kd_order

from .model_helpers import eval_model


def _kd_sorted(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, N, C) -> points in k-d order of their xyz, and the order (B, N)."""
    order = torch.from_numpy(kd_order(points[..., :3].numpy()))
    return torch.take_along_dim(points, order[..., None], dim=1), order


def _tree_automorphism(n: int, seed: int) -> torch.Tensor:
    """A random permutation that maps every k-d node onto a k-d node: at each node the
    two children are swapped with probability 1/2 (within-leaf orders included)."""
    rng = np.random.default_rng(seed)
    perm = np.arange(n)
    size = 2
    while size <= n:
        blocks = perm.reshape(n // size, 2, size // 2)
        flip = rng.random(n // size) < 0.5
        blocks[flip] = blocks[flip][:, ::-1]
        perm = blocks.reshape(n)
        size *= 2
    return torch.from_numpy(perm.copy())


@pytest.mark.parametrize("name", ["tiny_cls", "tiny_semseg", "tiny_partseg"])
def test_output_independent_of_input_order_after_kd_order(name: str) -> None:
    model = eval_model(name)
    cfg = model.config
    n = 2 * cfg.min_points
    points = torch.randn(2, n, cfg.in_channels)
    shuffle = torch.stack([torch.randperm(n) for _ in range(2)])
    shuffled = torch.take_along_dim(points, shuffle[..., None], dim=1)
    kw = {"category": torch.tensor([1, 4])} if cfg.task == "partseg" else {}
    a_pts, a_order = _kd_sorted(points)
    b_pts, b_order = _kd_sorted(shuffled)
    with torch.no_grad():
        a, b = model(a_pts, **kw), model(b_pts, **kw)
    if cfg.task == "cls":
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
        return
    # Per-point logits, scattered back to the points' original indices.
    a_orig = torch.empty_like(a).scatter_(1, a_order[..., None].expand_as(a), a)
    b_index = torch.take_along_dim(shuffle, b_order, dim=1)
    b_orig = torch.empty_like(b).scatter_(1, b_index[..., None].expand_as(b), b)
    torch.testing.assert_close(a_orig, b_orig, rtol=1e-5, atol=1e-6)


def test_a_shuffled_millimetre_cloud_gives_the_same_sequence_and_logits() -> None:
    """On S3DIS's millimetre precision points tie on every axis; the k-d rule breaks
    those ties by the other coordinates, not by the input index, so a shuffled copy
    of the cloud is put in the same point sequence and the network (seeded, eval mode)
    gives the same logits, exactly: the same values reach the same operations."""
    model = eval_model("tiny_cls")
    rng = np.random.default_rng(7)
    n = 1024
    cloud = np.round(rng.random((n, 3)) * [1.0, 1.0, 0.3], 3).astype(np.float32)
    assert len(np.unique(cloud[:, 2])) < n // 2, "the cloud should tie on z"
    shuffled = cloud[rng.permutation(n)]
    a = cloud[kd_order(cloud)]
    b = shuffled[kd_order(shuffled)]
    np.testing.assert_array_equal(a, b)
    with torch.no_grad():
        logits_a = model(torch.from_numpy(a)[None])
        logits_b = model(torch.from_numpy(b)[None])
    torch.testing.assert_close(logits_a, logits_b, rtol=0, atol=0)


@pytest.mark.parametrize("name", ["tiny_cls", "tiny_semseg", "paper_cls"])
def test_invariant_to_every_tree_automorphism(name: str) -> None:
    """Max-pools are symmetric, the non-local response is permutation-equivariant over
    regions: permuting children inside nodes changes nothing but the point order."""
    model = eval_model(name)
    cfg = model.config
    n = 2 * cfg.min_points
    points = torch.randn(1, n, cfg.in_channels)
    perm = _tree_automorphism(n, seed=3)
    assert not torch.equal(perm, torch.arange(n))
    with torch.no_grad():
        a = model(points)
        b = model(points[:, perm])
    if cfg.task == "cls":
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)
    else:
        torch.testing.assert_close(a[:, perm], b, rtol=1e-5, atol=1e-5)
