"""The torch ``Dataset`` over a folder written by :func:`prepare_modelnet40`."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import polars as pl
from torch.utils.data import Dataset

from contextnet3d.io.chunks import read_record
from contextnet3d.modelnet40.layout import SPLITS
from contextnet3d.modelnet40.prepare import MANIFEST, PREPARED, SHAPE_NAMES, labels_file, points_file

Item = dict[str, Any]


def unit_sphere(xyz: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """Points centred on their centroid and divided by the largest distance
    from it (PointNet++'s ``pc_normalize``), computed in float64. A cloud of
    one repeated point is only centred.

    Args:
        xyz: (N, 3) points.

    Returns:
        float32 (N, 3).
    """
    centred = xyz.astype(np.float64) - xyz.astype(np.float64).mean(axis=0)
    radius = float(np.sqrt((centred**2).sum(axis=1)).max()) if len(centred) else 0.0
    return (centred / radius if radius > 0 else centred).astype(np.float32)


def _missing(folder: Path, name: str) -> FileNotFoundError:
    return FileNotFoundError(
        f"expected {name} in {folder}: prepare it first with `contextnet3d prepare modelnet40 RAW {folder}`"
        " (a folder without prepared.json is an unfinished preparation: rerun it)"
    )


class ModelNet40(Dataset[Item]):
    """One split of a prepared ModelNet40 folder, memory-mapped: items are
    read from disk when asked for, so a loader holds only what it reads.

    ``dataset[i]`` is ``{"points": float32 (num_points, 3 or 6), "label":
    int64 scalar}``: the shape's first ``num_points`` points, xyz centred on
    their centroid and scaled into the unit sphere (normals as stored), then
    ``transform(item)`` when given.

    Args:
        prepared_dir: a folder written by :func:`prepare_modelnet40`.
        split: ``"train"`` or ``"test"``.
        num_points: points per item, the first ones of each shape (1024, as
            PointNet); at most the points stored.
        normals: add the normals as channels 3-5.
        transform: called on each item dict, its result returned.

    Attributes:
        shape_names: class names; a label indexes them.
        num_classes: how many classes.
        manifest: the split's rows of ``manifest.parquet`` (shape_id,
            class_name, label, row), in item order.

    Raises:
        FileNotFoundError: not a (finished) prepared folder.
        ValueError: a bad split or ``num_points``, or files that disagree.
    """

    def __init__(
        self,
        prepared_dir: str | os.PathLike[str],
        split: str = "train",
        *,
        num_points: int = 1024,
        normals: bool = False,
        transform: Callable[[Item], Any] | None = None,
    ) -> None:
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        self.folder = Path(prepared_dir)
        self.split = split
        for name in (PREPARED, MANIFEST, SHAPE_NAMES, points_file(split), labels_file(split)):
            if not (self.folder / name).is_file():
                raise _missing(self.folder, name)
        record = read_record(self.folder / PREPARED) or {}
        if record.get("dataset") != "modelnet40":
            raise ValueError(f"{self.folder} holds a prepared {record.get('dataset')!r} dataset, not modelnet40")
        names = (self.folder / SHAPE_NAMES).read_text(encoding="utf-8").splitlines()
        self.shape_names = [name.strip() for name in names if name.strip()]
        self.num_classes = len(self.shape_names)
        self.manifest = (
            pl.read_parquet(self.folder / MANIFEST).filter(pl.col("split") == split).sort("row").drop("split")
        )
        self.num_points = num_points
        self.channels = 6 if normals else 3
        self.transform = transform
        self._arrays: tuple[np.ndarray, np.ndarray] | None = None
        points, labels = self._open()
        stored = points.shape[1]
        if not 1 <= num_points <= stored:
            raise ValueError(f"num_points must be 1-{stored} (the points stored per shape), got {num_points}")
        if len(points) != self.manifest.height or len(labels) != len(points):
            raise ValueError(
                f"{self.folder}: {len(points)} shapes in {points_file(split)}, {len(labels)} labels, "
                f"{self.manifest.height} manifest rows: the folder is damaged; delete it and prepare again"
            )

    def _open(self) -> tuple[np.ndarray, np.ndarray]:
        # Opened on first use in each process, so a Dataset pickled to loader
        # workers carries paths, not mapped arrays.
        if self._arrays is None:
            self._arrays = (
                np.load(self.folder / points_file(self.split), mmap_mode="r"),
                np.load(self.folder / labels_file(self.split), mmap_mode="r"),
            )
        return self._arrays

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_arrays"] = None
        return state

    def __len__(self) -> int:
        return self.manifest.height

    def __getitem__(self, index: int) -> Any:
        if not -len(self) <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} shapes")
        points, labels = self._open()
        cloud = np.array(points[index, : self.num_points, : self.channels], dtype=np.float32)
        cloud[:, :3] = unit_sphere(cloud[:, :3])
        item: Item = {"points": cloud, "label": np.int64(labels[index])}
        return self.transform(item) if self.transform is not None else item
