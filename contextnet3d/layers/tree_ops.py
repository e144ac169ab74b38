"""Moving features between levels of a balanced k-d tree.

With the points in k-d order every aligned run of 2^k points is a tree node, so a
tensor (B, N / s, C) of per-node features becomes the features of the parent nodes
(s * k points each) by viewing it as (B, N / (s * k), k, C). Nothing is gathered.
"""

from __future__ import annotations

from torch import Tensor


def tree_max_pool(x: Tensor, fan_in: int) -> Tensor:
    """Max over each group of ``fan_in`` consecutive nodes (the symmetric function g).

    Args:
        x: (B, M, C) features of M nodes in k-d order.
        fan_in: children per parent; must divide M.

    Returns:
        (B, M // fan_in, C) parent features.
    """
    if fan_in == 1:
        return x
    b, m, c = x.shape
    return x.view(b, m // fan_in, fan_in, c).amax(dim=2)


def broadcast_add_(fine: Tensor, coarse: Tensor) -> Tensor:
    """Adds each coarse node's vector to every finer node inside it, in place on ``fine``.

    Args:
        fine: (B, M * k, C), written in place (must not be needed by autograd as is).
        coarse: (B, M, C) or (B, 1, C).

    Returns:
        ``fine``, now fine + coarse broadcast along the tree.
    """
    b, n, c = fine.shape
    m = coarse.shape[1]
    if m == n:
        return fine.add_(coarse)
    fine.view(b, m, n // m, c).add_(coarse.unsqueeze(2))
    return fine
