"""Fixtures of the ModelNet40 tests: the real samples (linked into a tree of
the layout, never copied into the repository), small generated trees, and a
numpy reading of the files written from docs/reference-semantics.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO.parent / "shared" / "data" / "modelnet40"
RESAMPLED = SAMPLES / "modelnet40_normal_resampled"
MESHES = SAMPLES / "off"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"ModelNet40 samples not found at {path} (../shared/data beside the repository)")
    return path


def reference_resampled(path: Path, num_points: int) -> np.ndarray:
    """A ``modelnet40_normal_resampled`` file, per the reference doc: comma
    separated x,y,z,nx,ny,nz lines; the first ``num_points`` are kept."""
    return np.loadtxt(path, delimiter=",", dtype=np.float64)[:num_points]


def reference_unit_sphere(xyz: np.ndarray) -> np.ndarray:
    """Centre on the centroid, divide by the largest distance (the reference doc's loader rule)."""
    centred = xyz - xyz.mean(axis=0)
    return centred / np.linalg.norm(centred, axis=1).max()


@pytest.fixture
def real_resampled(tmp_path: Path) -> Path:
    """The real sample shapes in the resampled layout, with split lists
    written here (the sample has none): every fourth shape is a test shape."""
    source = need(RESAMPLED)
    root = tmp_path / "modelnet40_normal_resampled"
    root.mkdir()
    (root / "modelnet40_shape_names.txt").symlink_to(source / "modelnet40_shape_names.txt")
    ids = []
    for folder in sorted(p for p in source.iterdir() if p.is_dir()):
        (root / folder.name).symlink_to(folder)
        ids += sorted(f.stem for f in folder.glob("*.txt"))
    (root / "modelnet40_train.txt").write_text("".join(f"{i}\n" for k, i in enumerate(ids) if k % 4))
    (root / "modelnet40_test.txt").write_text("".join(f"{i}\n" for k, i in enumerate(ids) if not k % 4))
    return root


def write_shape(root: Path, shape_id: str, points: np.ndarray) -> Path:
    path = root / shape_id.rsplit("_", 1)[0] / f"{shape_id}.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, points, fmt="%.6f", delimiter=",")
    return path


def make_resampled(root: Path, train: dict[str, np.ndarray], test: dict[str, np.ndarray],
                   names: list[str]) -> Path:  # fmt: skip
    """A generated resampled tree: shape files, the class names and both lists."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "modelnet40_shape_names.txt").write_text("".join(f"{n}\n" for n in names))
    for split, shapes in (("train", train), ("test", test)):
        for shape_id, points in shapes.items():
            write_shape(root, shape_id, points)
        (root / f"modelnet40_{split}.txt").write_text("".join(f"{i}\n" for i in shapes))
    return root


def random_shape(rng: np.random.Generator, n: int) -> np.ndarray:
    xyz = rng.normal(size=(n, 3)) * rng.uniform(0.5, 3) + rng.normal(size=3)
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return np.round(np.hstack([xyz, normals]), 6)


@pytest.fixture
def small_resampled(tmp_path: Path) -> Path:
    """Two classes (one with an underscore), 20 points a shape."""
    rng = np.random.default_rng(0)
    train = {i: random_shape(rng, 20) for i in ["chair_0001", "night_stand_0002", "chair_0003"]}
    test = {i: random_shape(rng, 20) for i in ["night_stand_0010", "chair_0011"]}
    return make_resampled(tmp_path / "resampled", train, test, ["chair", "lamp", "night_stand"])
