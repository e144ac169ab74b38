"""Rooms of points spread uniformly through a box: no geometry, exactly as many
points as asked, coordinates on a chosen lattice. For measuring the pipeline's
speed at a given size (the S3DIS benchmarks) and for stressing the block rules
(a centimetre lattice puts many points exactly on block edges), not for learning.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from contextnet3d.s3dis.room import CLASSES, Room


def uniform_room(
    points: int, *, size: Sequence[float] = (12.0, 9.0, 3.0), lattice: float = 0.001, seed: int = 0,
    area: str = "Area_0", name: str = "uniform_1",
) -> Room:  # fmt: skip
    """A room of ``points`` points uniform in ``[0, size)``, rounded to ``lattice``
    metres (S3DIS's millimetres by default), with random colours and labels; its
    ``xy64`` holds the float64 lattice values, as a parsed room's would.

    Args:
        points: how many.
        size: the box's x, y, z extent in metres.
        lattice: the coordinate step (0.01: a centimetre grid).
        seed: the room is a function of the seed.
        area, name: the room's place in a tree.
    """
    rng = np.random.default_rng(seed)
    per_metre = 1.0 / lattice
    steps = np.floor(np.asarray(size, np.float64) * per_metre + 1e-9).astype(np.int64)
    # Divided, not multiplied: k / 1000 is the float64 a parser reads for "k mm".
    exact = rng.integers(0, steps, (points, 3)) / per_metre
    return Room(
        area=area, name=name, xyz=exact.astype(np.float32), offset=np.zeros(3),
        rgb=rng.integers(0, 256, (points, 3), dtype=np.uint8), label=rng.integers(0, len(CLASSES), points, dtype=np.uint8),
        xy64=exact[:, :2].copy(),
    )  # fmt: skip


def write_uniform_room(
    room_dir: str | Path, points: int, *, size: Sequence[float] = (12.0, 9.0, 3.0), origin: Sequence[float] = (0.0, 0.0, 0.0),
    seed: int = 0,
) -> int:  # fmt: skip
    """A :func:`uniform_room` in S3DIS's raw layout: ``room_dir/Annotations/<class>_1.txt``,
    one file per class, ``x y z r g b`` lines in millimetres, shifted by ``origin``
    (S3DIS rooms do not start at zero). Returns the bytes written."""
    from contextnet3d.synthetic.writer import write_points

    room = uniform_room(points, size=size, seed=seed)
    annotations = Path(room_dir) / "Annotations"
    annotations.mkdir(parents=True, exist_ok=True)
    xyz = room.xyz.astype(np.float64) + np.asarray(origin, np.float64)
    total = 0
    for k, name in enumerate(CLASSES):
        mine = room.label == k
        path = annotations / f"{name}_1.txt"
        write_points(path, xyz[mine], room.rgb[mine])
        total += path.stat().st_size
    return total
