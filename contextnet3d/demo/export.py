"""Labelled rooms as PLY files (binary little-endian), which CloudCompare,
MeshLab and Open3D open: per point ``x y z`` (float32, the room's raw
coordinates), ``red green blue`` (the class colour of the prediction),
``label`` (the predicted class) and ``truth`` (the ground-truth class)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contextnet3d.demo.figures import CLASS_COLOURS
from contextnet3d.io import write_atomically
from contextnet3d.s3dis.room import CLASSES, Room

PLY_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
     ("label", "u1"), ("truth", "u1")]
)  # fmt: skip


def write_ply(path: Path, room: Room, labels: np.ndarray) -> Path:
    """Writes every point of ``room`` with its predicted class.

    Args:
        path: the .ply file (written atomically).
        room: the room (its labels are the truth).
        labels: (N,) predicted classes.
    """
    if len(labels) != len(room):
        raise ValueError(f"{path}: {len(labels)} predictions for a room of {len(room)} points")
    rows = np.empty(len(room), dtype=PLY_DTYPE)
    raw = room.xyz.astype(np.float64) + room.offset
    for axis, name in enumerate("xyz"):
        rows[name] = raw[:, axis]
    colours = (CLASS_COLOURS[labels] * 255).round().astype(np.uint8)
    for axis, name in enumerate(("red", "green", "blue")):
        rows[name] = colours[:, axis]
    rows["label"], rows["truth"] = labels, room.label
    header = "\n".join([
        "ply", "format binary_little_endian 1.0",
        f"comment {room.area}/{room.name} labelled by contextnet3d demo; classes: {' '.join(CLASSES)}",
        f"element vertex {len(room)}",
        "property float x", "property float y", "property float z",
        "property uchar red", "property uchar green", "property uchar blue",
        "property uchar label", "property uchar truth", "end_header",
    ]) + "\n"  # fmt: skip
    write_atomically(path, lambda p: p.write_bytes(header.encode("ascii") + rows.tobytes()))
    return path


def read_ply(path: Path) -> np.ndarray:
    """The rows of a PLY written by :func:`write_ply`."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    count = next(int(line.split()[2]) for line in header if line.startswith("element vertex"))
    rows = np.frombuffer(data[end:], dtype=PLY_DTYPE)
    if len(rows) != count:
        raise ValueError(f"{path}: header says {count} points, the file holds {len(rows)}")
    return rows
