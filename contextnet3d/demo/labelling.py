"""Whole-room labelling for the demo: every point of a room gets a class.

The room is cut on the training grid (squares of ``block_size`` from the room's
minimum corner); each square's points are shuffled and dealt into chunks of
``num_point`` (the last chunk topped up with repeats of the square's points), so
every point is fed to the network exactly once, with the features the prepared
training blocks have (``features="centered"``: x, y about the square's centre, z,
rgb in [0, 1], and x, y, z over the room's maxima), in k-d order. The logits of a
point (summed over its repeats) decide its class.

Until the project's whole-scene predictor (``contextnet3d.inference``) is in, this
is the demo's own; it labels exactly the points of the room, none left out.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from contextnet3d import _native
from contextnet3d.s3dis.dataset import CHANNEL_SLICES
from contextnet3d.s3dis.room import Room


def room_chunks(
    room: Room, *, num_point: int, block_size: float = 1.0, seed: int = 0
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int64]]:
    """The room dealt into chunks: (features float32 (B, num_point, 9), rows int64
    (B, num_point) into the room's points). Every point is in exactly one chunk at
    least once.

    Args:
        room: the room (xyz shifted to its minimum corner).
        num_point: points per chunk (the network's).
        block_size: side of the grid squares, metres (the training blocks').
        seed: the shuffle within each square.
    """
    xyz = np.asarray(room.xyz, dtype=np.float32)
    rng = np.random.default_rng(seed)
    cells = np.floor(xyz[:, :2].astype(np.float64) / block_size).astype(np.int64)
    cells = np.maximum(cells, 0)
    key = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]
    # Shuffle, then a stable sort by cell: each cell's points in random order.
    shuffled = rng.permutation(len(xyz))
    order = shuffled[np.argsort(key[shuffled], kind="stable")]
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    rows = []
    for members in np.split(order, bounds):
        chunks = -(-len(members) // num_point)
        pad = chunks * num_point - len(members)
        if pad:
            members = np.concatenate([members, rng.choice(members, pad)])
        rows.append(members.reshape(chunks, num_point))
    index = np.concatenate(rows)
    features = block_features(room, index, block_size)
    return features, index


def block_features(room: Room, index: npt.NDArray[np.int64], block_size: float) -> npt.NDArray[np.float32]:
    """PointNet's 9 channels of the chunks ``index`` with the ``centered`` frame:
    x, y minus their square's centre, z, rgb / 255, x / max_x, y / max_y, z / max_z."""
    xyz = np.asarray(room.xyz, dtype=np.float32)
    maxima = xyz.max(axis=0)
    p = xyz[index]  # (B, N, 3)
    # Every point of a chunk lies in one square: take it from the chunk's first point.
    origin = np.floor(p[:, :1, :2].astype(np.float64) / block_size) * block_size
    centre = (origin + block_size / 2).astype(np.float32)
    features = np.empty((*index.shape, 9), dtype=np.float32)
    features[..., :2] = p[..., :2] - centre
    features[..., 2] = p[..., 2]
    features[..., 3:6] = room.rgb[index].astype(np.float32) / 255.0
    features[..., 6:9] = p / np.maximum(maxima, 1e-6)
    return features


@torch.no_grad()
def label_room(
    model: nn.Module, room: Room, *, num_point: int, channels: str = "pointnet9", block_size: float = 1.0,
    batch_size: int = 16, seed: int = 0,
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]:  # fmt: skip
    """Labels every point of ``room``: (labels uint8 (N,), logits float32 (N, K)).

    Args:
        model: a trained segmentation network (points (B, N, C) -> (B, N, K)).
        room: the room.
        num_point: the network's points per block.
        channels: the input channel set it was trained on (``xyz``, ``xyzrgb``, ``pointnet9``).
        block_size: the training blocks' side, metres.
        batch_size: chunks per forward pass.
        seed: the deal of points into chunks.
    """
    features, index = room_chunks(room, num_point=num_point, block_size=block_size, seed=seed)
    # k-d order on the block-centred xyz, as the training pipeline orders blocks.
    order = _native.kd_order(np.ascontiguousarray(features[..., :3]))
    features = np.take_along_axis(features, order[..., None], axis=1)
    index = np.take_along_axis(index, order, axis=1)
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    sums: npt.NDArray[np.float32] | None = None
    try:
        for start in range(0, len(features), batch_size):
            batch = torch.from_numpy(features[start : start + batch_size, :, CHANNEL_SLICES[channels]]).to(device)
            logits = model(batch).float().cpu().numpy()
            if sums is None:
                sums = np.zeros((len(room), logits.shape[-1]), dtype=np.float32)
            np.add.at(sums, index[start : start + batch_size].ravel(), logits.reshape(-1, logits.shape[-1]))
    finally:
        model.train(was_training)
    assert sums is not None
    return sums.argmax(axis=1).astype(np.uint8), sums
