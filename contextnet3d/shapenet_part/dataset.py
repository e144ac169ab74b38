"""The torch ``Dataset`` over a folder written by :func:`prepare_shapenet_part`."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from torch.utils.data import Dataset

from contextnet3d.io.chunks import read_record
from contextnet3d.modelnet40.dataset import unit_sphere
from contextnet3d.shapenet_part.categories import (
    CATEGORIES,
    CATEGORY_PARTS,
    NUM_CATEGORIES,
    NUM_PARTS,
    category_of_part,
)
from contextnet3d.shapenet_part.prepare import MANIFEST, PARTS, POINTS, PREPARED

Item = dict[str, Any]
#: A split name -> the stored splits it joins.
SPLIT_PARTS = {"train": ("train",), "val": ("val",), "test": ("test",), "trainval": ("train", "val")}


class ShapeNetPart(Dataset[Item]):
    """One split of a prepared ShapeNet part folder, memory-mapped.

    ``dataset[i]`` is ``{"points": float32 (n_i, 3 or 6), "labels": int64
    (n_i,) global part ids, "category": int64 scalar}`` with every point of
    the shape, then ``transform(item)`` when given (resampling to a fixed
    count, e.g. 2048, belongs there: shapes differ in size).

    xyz is normalised to the unit sphere by default (centred on the centroid,
    divided by the largest distance), as PointNet++'s loader of this layout
    does before it samples points (its ``normalize=True``); ``normalize=False``
    gives the points as stored. Normals are never changed.

    Args:
        prepared_dir: a folder written by :func:`prepare_shapenet_part`.
        split: ``"train"``, ``"val"``, ``"test"`` or ``"trainval"`` (train then
            val, PointNet++'s training set).
        normals: add the normals as channels 3-5.
        transform: called on each item dict, its result returned.
        normalize: scale xyz into the unit sphere (default True).

    Attributes:
        categories: the 16 category names; ``category`` indexes them.
        parts_of_category: per category, the range of its global part ids.
        category_of_part: int64 (50,), the category of every part id.
        num_classes: 50 (parts).
        num_categories: 16.
        manifest: the split's rows of ``manifest.parquet``, in item order.

    Raises:
        FileNotFoundError: not a (finished) prepared folder.
        ValueError: a bad split, or files that disagree.
    """

    categories: list[str] = CATEGORIES
    parts_of_category: list[range] = list(CATEGORY_PARTS.values())
    num_classes: int = NUM_PARTS
    num_categories: int = NUM_CATEGORIES

    def __init__(
        self,
        prepared_dir: str | os.PathLike[str],
        split: str = "train",
        *,
        normals: bool = False,
        transform: Callable[[Item], Any] | None = None,
        normalize: bool = True,
    ) -> None:
        if split not in SPLIT_PARTS:
            raise ValueError(f"split must be one of {list(SPLIT_PARTS)}, got {split!r}")
        self.folder = Path(prepared_dir)
        self.split = split
        for name in (PREPARED, MANIFEST, POINTS, PARTS):
            if not (self.folder / name).is_file():
                raise FileNotFoundError(
                    f"expected {name} in {self.folder}: prepare it first with "
                    f"`contextnet3d prepare shapenet-part RAW {self.folder}` "
                    "(a folder without prepared.json is an unfinished preparation: rerun it)"
                )
        record = read_record(self.folder / PREPARED) or {}
        if record.get("dataset") != "shapenet_part":
            raise ValueError(f"{self.folder} holds a prepared {record.get('dataset')!r} dataset, not shapenet_part")
        manifest = pl.read_parquet(self.folder / MANIFEST)
        self.manifest = pl.concat([manifest.filter(pl.col("split") == part) for part in SPLIT_PARTS[split]])
        self.category_of_part = category_of_part()
        self.channels = 6 if normals else 3
        self.transform = transform
        self.normalize = normalize
        self._start = self.manifest["start"].to_numpy()
        self._count = self.manifest["count"].to_numpy()
        self._category = self.manifest["category_index"].to_numpy()
        self._arrays: tuple[np.ndarray, np.ndarray] | None = None
        points, parts = self._open()
        end = int((self._start + self._count).max()) if len(self._start) else 0
        if len(points) != len(parts) or end > len(points):
            raise ValueError(
                f"{self.folder}: {len(points)} points, {len(parts)} part labels, the manifest reaches row {end}: "
                "the folder is damaged; delete it and prepare again"
            )

    def _open(self) -> tuple[np.ndarray, np.ndarray]:
        # Opened on first use in each process: a Dataset pickled to loader
        # workers carries paths, not mapped arrays.
        if self._arrays is None:
            self._arrays = (
                np.load(self.folder / POINTS, mmap_mode="r"),
                np.load(self.folder / PARTS, mmap_mode="r"),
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
        points, parts = self._open()
        rows = slice(int(self._start[index]), int(self._start[index] + self._count[index]))
        cloud = np.array(points[rows, : self.channels], dtype=np.float32)
        if self.normalize:
            cloud[:, :3] = unit_sphere(cloud[:, :3])
        item: Item = {
            "points": cloud,
            "labels": parts[rows].astype(np.int64),
            "category": np.int64(self._category[index]),
        }
        return self.transform(item) if self.transform is not None else item
