"""PointNet's ``modelnet40_ply_hdf5_2048``: ``ply_data_{train0-4,test0-1}.h5``
with ``data`` (B, 2048, 3) float32, ``normal`` (B, 2048, 3) and ``label`` (B, 1),
listed by ``train_files.txt`` / ``test_files.txt``; ``shape_names.txt`` holds
the class names (label = line index). Where ``ply_data_train_0_id2file.json``
and its siblings are present, they give each row's shape (``airplane/airplane_0627.ply``).

The lists hold paths as PointNet's repository saw them
(``data/modelnet40_ply_hdf5_2048/ply_data_train0.h5``): a file is looked for
by its name in the folder read. h5py is needed (the ``hdf5`` extra).
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contextnet3d import DataFormatError
from contextnet3d.io.chunks import file_stamp
from contextnet3d.modelnet40.layout import SPLITS, Layout, Shape, check_points, read_name_list, read_shape_names

NAME = "modelnet40_ply_hdf5_2048"
SHAPE_NAMES = "shape_names.txt"
POINTS_PER_SHAPE = 2048
_NUMBERED = re.compile(r"^(?P<stem>.*?)(?P<number>\d+)$")


def split_list(split: str) -> str:
    return f"{split}_files.txt"


def _h5py() -> Any:
    try:
        import h5py
    except ImportError:
        raise ImportError(f"reading {NAME} needs h5py: pip install 'contextnet3d[hdf5]'") from None
    return h5py


def _expect(root: Path, name: str) -> Path:
    path = root / name
    if not path.is_file():
        raise DataFormatError(f"expected {name} in {root}: is this {NAME}?")
    return path


def _id_listing(path: Path) -> Path | None:
    """``<stem>_<k>_id2file.json`` beside ``<stem><k>.h5``, when there is one."""
    match = _NUMBERED.match(path.stem)
    listing = path.with_name(f"{match['stem']}_{match['number']}_id2file.json") if match else None
    return listing if listing is not None and listing.is_file() else None


def _shape_ids(path: Path, rows: int) -> list[str]:
    """Row ids from ``<stem>_<k>_id2file.json`` beside ``<stem><k>.h5``, else ``<file>:<row>``."""
    listing = _id_listing(path)
    if listing is not None:
        try:
            entries = json.loads(listing.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise DataFormatError(f"{listing}: not a JSON list of shape files ({error})") from None
        if not isinstance(entries, list) or len(entries) != rows:
            raise DataFormatError(f"{listing}: expected a list of {rows} shape files, one per row of {path.name}")
        return [Path(str(entry)).stem for entry in entries]
    return [f"{path.name}:{row}" for row in range(rows)]


def _open(path: Path, names: list[str]) -> tuple[int, int, npt.NDArray[np.int64]]:
    """(shapes, points per shape, labels) of one file, its arrays checked."""
    h5py = _h5py()
    try:
        handle = h5py.File(path, "r")
    except OSError as error:
        raise DataFormatError(f"{path}: not an HDF5 file ({error})") from None
    with handle:
        missing = [key for key in ("data", "normal", "label") if key not in handle]
        if missing:
            raise DataFormatError(
                f"{path}: no {', '.join(repr(m) for m in missing)} dataset (has {sorted(handle.keys())}); "
                f"{NAME} files hold data, normal and label"
            )
        data, normal, label = handle["data"], handle["normal"], handle["label"]
        if data.ndim != 3 or data.shape[2] != 3 or normal.shape != data.shape:
            raise DataFormatError(
                f"{path}: data {data.shape} and normal {normal.shape} must both be (B, P, 3)"
            )
        labels = np.asarray(label[()]).reshape(-1)
        if labels.shape[0] != data.shape[0]:
            raise DataFormatError(f"{path}: {labels.shape[0]} labels for {data.shape[0]} shapes")
        bad = np.flatnonzero((labels < 0) | (labels >= len(names)))
        if bad.size:
            raise DataFormatError(
                f"{path}: row {bad[0]} has label {labels[bad[0]]}, outside 0-{len(names) - 1} ({SHAPE_NAMES})"
            )
        return data.shape[0], data.shape[1], labels.astype(np.int64)


def find_hdf5(root: Path, num_points: int | None = None) -> Layout:
    """The shapes of a ``modelnet40_ply_hdf5_2048`` folder.

    Args:
        root: the folder (holding ``train_files.txt``).
        num_points: points kept per shape, the first ones (default: all, 2048).

    Raises:
        DataFormatError: a missing list or listed file, a file without
            ``data`` / ``normal`` / ``label``, a label outside the class names.
        ImportError: h5py is not installed.
    """
    names_path = _expect(root, SHAPE_NAMES)
    shape_names = read_shape_names(names_path)
    lists = [_expect(root, split_list(split)) for split in SPLITS]

    @functools.lru_cache(maxsize=1)
    def points_of(path: Path) -> npt.NDArray[np.float32]:
        # Shapes are read in file order: one whole file in memory at a time.
        with _h5py().File(path, "r") as handle:
            return np.concatenate([handle["data"][()], handle["normal"][()]], axis=2).astype(np.float32)

    def reader(path: Path, row: int, keep: int) -> Callable[[], npt.NDArray[np.float32]]:
        return lambda: check_points(path, points_of(path)[row], keep)

    files: list[tuple[str, Path, int, int, npt.NDArray[np.int64]]] = []
    for split, list_path in zip(SPLITS, lists):
        for number, listed in read_name_list(list_path, "HDF5 files"):
            path = root / Path(listed).name
            if not path.is_file():
                raise DataFormatError(f"{list_path}, line {number} lists {listed}: expected {path.name} in {root}")
            files.append((split, path, *_open(path, shape_names)))
    sizes = {path.name: points for _, path, _, points, _ in files}
    if num_points is None and len(set(sizes.values())) > 1:
        raise DataFormatError(f"the files hold different point counts ({sizes}): choose num_points / --points")
    keep = num_points if num_points is not None else next(iter(sizes.values()), POINTS_PER_SHAPE)
    shapes: dict[str, list[Shape]] = {split: [] for split in SPLITS}
    stamps = [file_stamp(names_path), *(file_stamp(p) for p in lists)]
    for split, path, count, _, labels in files:
        stamp = file_stamp(path)
        stamps.append(stamp)
        listing = _id_listing(path)
        if listing is not None:
            stamps.append(file_stamp(listing))
        for row, shape_id in enumerate(_shape_ids(path, count)):
            label = int(labels[row])
            shapes[split].append(
                Shape(split, shape_id, shape_names[label], label, [*stamp, row], reader(path, row, keep))
            )
    return Layout(
        source="hdf5", root=root, shape_names=shape_names, shapes=shapes, num_points=keep, stamps=stamps,
        parallel=False,  # one file's arrays are cached in this process, and reading them is quick
    )
