"""Box-world indoor rooms written in S3DIS's raw layout
(``Area_N/<room>/Annotations/<class>_<k>.txt``, ``x y z r g b`` lines in millimetres).

Each room is a floor, a ceiling and four walls sampled on their surfaces, with a
table, chairs and clutter boxes at random places, every surface jittered by a few
millimetres of scanner noise. The classes differ in geometry (height, size, shape)
more than in colour, which is drawn around a per-class tone with a wide spread.
Small and fast: for tests and benchmarks of the pipeline, not a benchmark of
accuracy.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

#: Class name -> S3DIS label of the classes these rooms hold.
ROOM_CLASSES = {"ceiling": 0, "floor": 1, "wall": 2, "table": 7, "chair": 8, "clutter": 12}
_TONES = {"ceiling": 200, "floor": 120, "wall": 180, "table": 140, "chair": 100, "clutter": 150}


def _box_surface(rng: np.random.Generator, low: np.ndarray, high: np.ndarray, n: int) -> np.ndarray:
    """n points uniformly on the surface of the box [low, high] (by face area)."""
    size = high - low
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]] * 2)
    faces = rng.choice(6, size=n, p=areas / areas.sum())
    points = low + rng.random((n, 3)) * size
    axis = faces % 3
    points[np.arange(n), axis] = np.where(faces < 3, low[axis], high[axis])
    return points


def _room(rng: np.random.Generator, points: int) -> dict[str, list[np.ndarray]]:
    w, d, h = rng.uniform(4.0, 7.0), rng.uniform(3.0, 6.0), rng.uniform(2.6, 3.2)
    parts: dict[str, list[np.ndarray]] = {name: [] for name in ROOM_CLASSES}
    share = points // 10

    def plane(axis: int, value: float, n: int) -> np.ndarray:
        p = rng.random((n, 3)) * np.array([w, d, h])
        p[:, axis] = value
        return p

    parts["floor"].append(plane(2, 0.0, 2 * share))
    parts["ceiling"].append(plane(2, h, 2 * share))
    for axis, value in ((0, 0.0), (0, w), (1, 0.0), (1, d)):
        parts["wall"].append(plane(axis, value, share // 2))
    cx, cy = rng.uniform(1.5, w - 1.5), rng.uniform(1.5, d - 1.5)
    top = np.array([cx - 0.8, cy - 0.5, 0.72])
    parts["table"].append(_box_surface(rng, top, top + np.array([1.6, 1.0, 0.04]), share))
    for k in range(4):
        angle = k * np.pi / 2 + rng.uniform(-0.3, 0.3)
        x, y = cx + 1.1 * np.cos(angle), cy + 0.8 * np.sin(angle)
        seat = np.array([x - 0.22, y - 0.22, 0.0])
        parts["chair"].append(_box_surface(rng, seat, seat + np.array([0.44, 0.44, 0.9]), share // 4))
    for _ in range(3):
        corner = np.array([rng.uniform(0.1, w - 0.6), rng.uniform(0.1, d - 0.6), 0.0])
        parts["clutter"].append(_box_surface(rng, corner, corner + rng.uniform(0.2, 0.5, 3), share // 3))
    return parts


def write_s3dis_tree(
    root: str | Path, *, areas: Sequence[int] = (1, 2), rooms_per_area: int = 1,
    points_per_room: int = 20_000, seed: int = 0,
) -> Path:  # fmt: skip
    """Writes ``root/Area_N/room_K/Annotations/*.txt`` and returns ``root``.

    Args:
        root: the dataset folder to create (it plays Stanford3dDataset_v1.2_Aligned_Version).
        areas: area numbers.
        rooms_per_area: rooms in each area.
        points_per_room: about this many points per room.
        seed: every room is a function of (seed, area, room).
    """
    root = Path(root)
    for area in areas:
        for k in range(1, rooms_per_area + 1):
            rng = np.random.default_rng((seed, area, k))
            annotations = root / f"Area_{area}" / f"room_{k}" / "Annotations"
            annotations.mkdir(parents=True, exist_ok=True)
            for name, pieces in _room(rng, points_per_room).items():
                for i, xyz in enumerate(pieces, start=1):
                    xyz = xyz + rng.normal(0.0, 0.003, xyz.shape)
                    rgb = np.clip(rng.normal(_TONES[name], 40.0, (len(xyz), 3)), 0, 255).round()
                    np.savetxt(annotations / f"{name}_{i}.txt", np.hstack([xyz, rgb]), fmt="%.3f %.3f %.3f %d %d %d")
    return root
