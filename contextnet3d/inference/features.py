"""The network input of each pass, built as the training blocks are built
(``contextnet3d.s3dis.room_blocks``): PointNet's 9 channels ``cx, cy, z, r, g, b,
x/max_x, y/max_y, z/max_z`` in float32, computed in float64 and rounded once, so
a pass holding a training block's points gets that block's features bit for bit;
then the channel set the network was trained on, and k-d order per pass.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

from contextnet3d import _native
from contextnet3d.s3dis.dataset import CHANNEL_SLICES

Features = Literal["pointnet", "centered"]

#: ``(v / 255.0)`` rounded to float32, as the training blocks' colour channels.
_COLOUR = (np.arange(256, dtype=np.float64) / 255.0).astype(np.float32)


def pass_features(
    xyz: npt.NDArray[np.float32],
    rgb: npt.NDArray[np.uint8] | None,
    maxima: npt.NDArray[np.float64],
    points: npt.NDArray[np.int64],
    origins: npt.NDArray[np.float64],
    *,
    block_size: float,
    features: Features = "pointnet",
) -> npt.NDArray[np.float32]:
    """The 9 channels of passes: float32 (P, num_point, 9).

    Args:
        xyz: float32 (N, 3), the scene's points shifted to its minimum corner.
        rgb: uint8 (N, 3) or None (colour channels are then 0; only an ``xyz``
            network may be fed such passes).
        maxima: float64 (3,), the scene's maxima of ``xyz`` (the last three channels).
        points: int64 (P, num_point), the points of each pass.
        origins: float64 (P, 2), each pass's block origin (for ``centered``).
        block_size: block side (the centre is ``min + block_size / 2``).
        features: ``pointnet`` centres x, y on the minimum over the pass's points
            plus half a block (PointNet's rule, what ``prepare s3dis`` writes by
            default); ``centered`` on the block's centre.
    """
    p = xyz[points]  # (P, n, 3) float32
    half = block_size / 2.0
    if features == "pointnet":
        centre = p[:, :, :2].min(axis=1).astype(np.float64) + half
    elif features == "centered":
        centre = np.asarray(origins, dtype=np.float64) + half
    else:
        raise ValueError(f"features must be 'pointnet' or 'centered', got {features!r}")
    out = np.empty((*points.shape, 9), dtype=np.float32)
    out[:, :, :2] = (p[:, :, :2].astype(np.float64) - centre[:, None, :]).astype(np.float32)
    out[:, :, 2] = p[:, :, 2]
    if rgb is None:
        out[:, :, 3:6] = 0.0
    else:
        out[:, :, 3:6] = _COLOUR[rgb[points]]
    for axis in range(3):
        m = float(maxima[axis])
        out[:, :, 6 + axis] = (p[:, :, axis].astype(np.float64) / m).astype(np.float32) if m > 0 else 0.0
    return out


def network_input(
    features: npt.NDArray[np.float32], channels: str
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int64]]:
    """The channel set of a network and the k-d order of each pass.

    Args:
        features: float32 (P, n, 9) from :func:`pass_features`.
        channels: ``xyz``, ``xyzrgb`` or ``pointnet9`` (the checkpoint's).

    Returns:
        ``(points (P, n, C) in k-d order, order (P, n))``: ``points[q] =
        features[q, order[q], :C]``; the order is built on the first three
        channels, as training's ``KDOrder`` builds it.
    """
    if channels not in CHANNEL_SLICES:
        raise ValueError(f"channels must be one of {list(CHANNEL_SLICES)}, got {channels!r}")
    selected = features[:, :, CHANNEL_SLICES[channels]]
    order = _native.kd_order(np.ascontiguousarray(selected[:, :, :3]))
    return np.take_along_axis(selected, order[:, :, None], axis=1), order
