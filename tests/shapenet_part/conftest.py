"""Fixtures of the ShapeNet part tests: the real samples linked into the
layout (never copied into the repository), small generated trees, and the
category table as docs/reference-semantics.md writes it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO.parent / "shared" / "data" / "shapenet_part" / "shapenetcore_partanno_segmentation_benchmark_v0_normal"

#: The reference doc's line, verbatim: category and its part ids.
REFERENCE_TABLE = (
    "Airplane 0-3, Bag 4-5, Cap 6-7, Car 8-11, Chair 12-15, Earphone 16-18, Guitar 19-21, Knife 22-23, "
    "Lamp 24-27, Laptop 28-29, Motorbike 30-35, Mug 36-37, Pistol 38-40, Rocket 41-43, Skateboard 44-46, "
    "Table 47-49"
)


def reference_parts() -> dict[str, list[int]]:
    table = {}
    for entry in REFERENCE_TABLE.split(", "):
        name, span = entry.split()
        low, high = map(int, span.split("-"))
        table[name] = list(range(low, high + 1))
    return table


def reference_shape(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A shape file per the reference doc: ``x y z nx ny nz part`` lines, the part a float."""
    values = np.loadtxt(path, dtype=np.float64)
    return values[:, :6], values[:, 6].astype(np.int64)


SYNSETS = {"Airplane": "02691156", "Cap": "02954340", "Table": "04379243"}


def write_tree(root: Path, splits: dict[str, list[tuple[str, str, np.ndarray]]]) -> Path:
    """A generated tree: ``splits[split]`` lists (synset, id, values (n, 7))."""
    (root / "train_test_split").mkdir(parents=True, exist_ok=True)
    (root / "synsetoffset2category.txt").write_text("".join(f"{n}\t{s}\n" for n, s in SYNSETS.items()))
    for split, shapes in splits.items():
        for synset, shape_id, values in shapes:
            (root / synset).mkdir(exist_ok=True)
            np.savetxt(root / synset / f"{shape_id}.txt", values, fmt="%.6f", delimiter=" ")
        entries = [f"shape_data/{synset}/{shape_id}" for synset, shape_id, _ in shapes]
        (root / "train_test_split" / f"shuffled_{split}_file_list.json").write_text(json.dumps(entries))
    return root


def random_part_shape(rng: np.random.Generator, n: int, parts: list[int]) -> np.ndarray:
    xyz = rng.normal(size=(n, 3)) * 0.3 + 0.1
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return np.round(np.hstack([xyz, normals, rng.choice(parts, size=(n, 1))]), 6)


@pytest.fixture
def small_tree(tmp_path: Path) -> Path:
    """Airplane, Cap and Table shapes of 10-30 points in all three splits."""
    rng = np.random.default_rng(0)
    parts = reference_parts()

    def shape(name: str, shape_id: str, n: int) -> tuple[str, str, np.ndarray]:
        return SYNSETS[name], shape_id, random_part_shape(rng, n, parts[name])

    return write_tree(tmp_path / "raw", {
        "train": [shape("Airplane", "a1", 12), shape("Table", "t1", 30), shape("Cap", "c1", 10)],
        "val": [shape("Cap", "c2", 15)],
        "test": [shape("Table", "t2", 20), shape("Airplane", "a2", 11)],
    })  # fmt: skip


@pytest.fixture
def real_tree(tmp_path: Path) -> Path:
    """The real sample shapes, linked, with split lists written here (the
    sample has none): the first four train, the fifth val, the rest test."""
    if not SAMPLES.is_dir():
        pytest.skip(f"ShapeNet part samples not found at {SAMPLES} (../shared/data beside the repository)")
    root = tmp_path / "shapenet"
    (root / "train_test_split").mkdir(parents=True)
    (root / "synsetoffset2category.txt").symlink_to(SAMPLES / "synsetoffset2category.txt")
    entries = []
    for folder in sorted(p for p in SAMPLES.iterdir() if p.is_dir()):
        (root / folder.name).symlink_to(folder)
        entries += [f"shape_data/{folder.name}/{f.stem}" for f in sorted(folder.glob("*.txt"))]
    for split, chosen in (("train", entries[:4]), ("val", entries[4:5]), ("test", entries[5:])):
        (root / "train_test_split" / f"shuffled_{split}_file_list.json").write_text(json.dumps(chosen))
    return root
