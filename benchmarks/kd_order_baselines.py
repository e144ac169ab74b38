"""Baselines that `kd_order` is measured against (benchmarks only, not the package).

`numpy_kd_order` is the fastest plain-numpy ordering we could write: level by
level, every node of every cloud of the batch at once, one argpartition per
level on integer keys that pack (coordinate, original index). It is a cost
baseline, not a reference: the project's rule (reference-semantics.md, "k-d
ordering") breaks a tie on the split axis by the other two coordinates, in
axis order, before the index, which 64-bit keys cannot pack; this baseline
breaks ties by the index alone (the rule's earlier version). Its order
equals the native kernel's only where no two points of a node tie on its
split axis, as in the uniform random float32 clouds benchmarks/native_kernels.py
times (and checks equal); on millimetre-rounded data they differ.
"""

from __future__ import annotations

import numpy as np


def _sortable_bits(values: np.ndarray) -> np.ndarray:
    """float32 -> uint32 whose unsigned order is the numeric order (-0.0 == 0.0)."""
    bits = (values + np.float32(0.0)).view(np.uint32)
    negative = (bits >> np.uint32(31)).astype(bool)
    return np.where(negative, ~bits, bits | np.uint32(0x8000_0000))


def numpy_kd_order(points: np.ndarray) -> np.ndarray:
    """(B, N, 3) float32 -> (B, N) int64 k-d order, N a power of two; ties on
    the split axis by the original index (see the module's docstring)."""
    batch, n, _ = points.shape
    order = np.broadcast_to(np.arange(n, dtype=np.int64), (batch, n)).copy()
    size = n
    while size >= 2:
        nodes = n // size
        node_order = order.reshape(batch, nodes, size)
        pts = np.take_along_axis(points, order[:, :, None], axis=1).reshape(batch, nodes, size, 3)
        extent = pts.max(axis=2) - pts.min(axis=2)  # (B, nodes, 3)
        axis = extent.argmax(axis=2)  # first maximum: the lowest axis on ties
        coord = np.take_along_axis(pts, axis[:, :, None, None], axis=3)[..., 0]
        keys = (_sortable_bits(coord).astype(np.uint64) << np.uint64(32)) | node_order.astype(np.uint64)
        part = np.argpartition(keys, size // 2 - 1, axis=2) if size > 2 else np.argsort(keys, axis=2)
        order = np.take_along_axis(node_order, part, axis=2).reshape(batch, n)
        size //= 2
    return order


def ckdtree_build(points: np.ndarray) -> None:
    """Builds scipy's balanced k-d tree (leaf size 1) for each cloud."""
    from scipy.spatial import cKDTree

    for cloud in points:
        cKDTree(cloud, leafsize=1, balanced_tree=True, compact_nodes=False, copy_data=False)
