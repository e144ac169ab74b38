"""Shared fixtures of the S3DIS tests: the real sample rooms and a numpy
reference written from docs/reference-semantics.md (not from the Rust code)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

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
        "xyz": (raw[:, :3] - offset).astype(np.float32),
        "offset": offset,
        "rgb": raw[:, 3:6].astype(np.uint8),
        "label": np.concatenate(labels),
    }


def write_room(root: Path, files: dict[str, bytes], area: str = "Area_9", room: str = "office_1") -> Path:
    """A room folder with the given annotation files (name -> raw bytes)."""
    annotations = root / area / room / "Annotations"
    annotations.mkdir(parents=True)
    for name, data in files.items():
        (annotations / name).write_bytes(data)
    return annotations.parent
