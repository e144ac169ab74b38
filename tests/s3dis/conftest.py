"""Shared fixtures of the S3DIS tests: the real sample rooms and a numpy
reference written from docs/reference-semantics.md (not from the Rust code)."""

from __future__ import annotations

import dataclasses

from pathlib import Path

import numpy as np
import pytest

from contextnet3d.s3dis import Room
from contextnet3d.synthetic import uniform_room

REPO = Path(__file__).resolve().parents[2]
#: The sample rooms live beside the project (../shared/data), not in it.
S3DIS_RAW = REPO.parent / "shared" / "data" / "s3dis" / "Stanford3dDataset_v1.2_Aligned_Version"
REAL_ROOMS = ["Area_1/conferenceRoom_1", "Area_5/conferenceRoom_1"]

CLASSES = [
    "ceiling", "floor", "wall", "beam", "column", "window", "door",
    "table", "chair", "sofa", "bookcase", "board", "clutter",
]  # fmt: skip


@pytest.fixture(params=REAL_ROOMS)
def real_room_dir(request: pytest.FixtureRequest) -> Path:
    path = S3DIS_RAW / request.param
    if not path.is_dir():
        pytest.skip(f"sample S3DIS rooms not found at {path} (../shared/data beside the repository)")
    return path


@pytest.fixture
def raw_root() -> Path:
    if not S3DIS_RAW.is_dir():
        pytest.skip(f"sample S3DIS rooms not found at {S3DIS_RAW} (../shared/data beside the repository)")
    return S3DIS_RAW


def reference_load_room(room_dir: Path) -> dict[str, np.ndarray]:
    """The reader, per the reference doc: files in name order, class before
    the first ``_`` (else clutter), xyz shifted to the room's minimum."""
    parts, labels = [], []
    for path in sorted((room_dir / "Annotations").glob("*.txt"), key=lambda p: p.name):
        values = np.loadtxt(path, dtype=np.float64, ndmin=2)
        parts.append(values)
        name = path.name.split("_")[0]
        labels.append(np.full(len(values), CLASSES.index(name) if name in CLASSES else 12, np.uint8))
    raw = np.concatenate(parts)
    offset = raw[:, :3].min(axis=0)
    return {
        # PointNet shifts in float64 and decides block membership on these.
        "xyz64": raw[:, :3] - offset,
        "xyz": (raw[:, :3] - offset).astype(np.float32),
        "offset": offset,
        "rgb": raw[:, 3:6].astype(np.uint8),
        "label": np.concatenate(labels),
    }


def all_real_room_dirs() -> list[Path]:
    """Every room folder of the sample tree (empty where it is absent)."""
    if not S3DIS_RAW.is_dir():
        return []
    return sorted(p.parent for p in S3DIS_RAW.glob("Area_*/*/Annotations") if p.is_dir())


def write_room(root: Path, files: dict[str, bytes], area: str = "Area_9", room: str = "office_1") -> Path:
    """A room folder with the given annotation files (name -> raw bytes)."""
    annotations = root / area / room / "Annotations"
    annotations.mkdir(parents=True)
    for name, data in files.items():
        (annotations / name).write_bytes(data)
    return annotations.parent


def reference_features(room: Room, indices: np.ndarray, origin: np.ndarray, block_size: float, centred: bool) -> np.ndarray:
    """The 9 channels of PointNet's room2blocks_plus_normalized (float64, then float32)."""
    xyz = room.xyz.astype(np.float64)
    maxima = xyz.max(axis=0)
    p = xyz[indices]
    out = np.zeros((len(indices), 9))
    if centred:
        cx, cy = origin[0] + block_size / 2, origin[1] + block_size / 2
    else:
        cx, cy = p[:, 0].min() + block_size / 2, p[:, 1].min() + block_size / 2
    out[:, 0] = p[:, 0] - cx
    out[:, 1] = p[:, 1] - cy
    out[:, 2] = p[:, 2]
    out[:, 3:6] = room.rgb[indices].astype(np.float64) / 255.0
    out[:, 6:9] = p / maxima
    return out.astype(np.float32)


def synthetic_room(n: int, seed: int) -> Room:
    # Coordinates on a 1 cm lattice: many points sit exactly on block edges.
    # Without xy64 the float32 xyz decides, as the references here assume.
    return dataclasses.replace(uniform_room(n, size=(4.2, 4.2, 4.2), lattice=0.01, seed=seed, name="synthetic_1"), xy64=None)
