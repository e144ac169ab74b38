"""``modelnet40_normal_resampled``: ``<class>/<class>_NNNN.txt`` files of
``x,y,z,nx,ny,nz`` lines (10,000 each), ``modelnet40_shape_names.txt`` (label =
line index) and the id lists ``modelnet40_train.txt`` / ``modelnet40_test.txt``;
a shape's class is its id without the trailing ``_NNNN``."""

from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np
import numpy.typing as npt

from contextnet3d import DataFormatError
from contextnet3d.io.chunks import file_stamp
from contextnet3d.io.numeric_text import read_numeric_lines
from contextnet3d.modelnet40.layout import SPLITS, Layout, Shape, check_points, read_name_list, read_shape_names

NAME = "modelnet40_normal_resampled"
SHAPE_NAMES = "modelnet40_shape_names.txt"
#: Points per file in the release.
POINTS_PER_FILE = 10_000
SHAPE_ID = re.compile(r"^(?P<cls>.+)_\d+$")
#: Errors of one kind shown before "... and N more".
SHOWN = 10


def split_list(split: str) -> str:
    return f"modelnet40_{split}.txt"


def expect(root: Path, name: str) -> Path:
    path = root / name
    if not path.is_file():
        raise DataFormatError(f"expected {name} in {root}: is this {NAME}?")
    return path


def read_shape(path: Path, num_points: int) -> npt.NDArray[np.float32]:
    """The first ``num_points`` points of a shape file, float32 (num_points, 6)."""
    return check_points(path, read_numeric_lines(path, 6, delimiter=",", max_rows=num_points), num_points)


def find_resampled(root: Path, num_points: int | None = None) -> Layout:
    """The shapes of a ``modelnet40_normal_resampled`` folder.

    Args:
        root: the folder (holding ``modelnet40_shape_names.txt``).
        num_points: points kept per shape, the first ones (default: all 10,000).

    Raises:
        DataFormatError: a missing name or split list, a bad id (the message
            names the list and line), an id whose file is missing.
    """
    num_points = POINTS_PER_FILE if num_points is None else num_points
    names_path = expect(root, SHAPE_NAMES)
    shape_names = read_shape_names(names_path)
    label_of = {name: label for label, name in enumerate(shape_names)}
    lists = [expect(root, split_list(split)) for split in SPLITS]
    shapes: dict[str, list[Shape]] = {}
    problems: list[str] = []
    seen: dict[str, str] = {}
    for split, list_path in zip(SPLITS, lists):
        shapes[split] = []
        for number, shape_id in read_name_list(list_path, "shape ids"):
            where = f"{list_path}, line {number}"
            match = SHAPE_ID.match(shape_id)
            if match is None:
                problems.append(f"{where}: {shape_id!r} is not an id <class>_NNNN")
                continue
            class_name = match["cls"]
            if class_name not in label_of:
                problems.append(f"{where}: the class {class_name!r} of {shape_id} is not in {names_path}")
                continue
            if shape_id in seen:
                problems.append(f"{where}: {shape_id} is listed again (first at {seen[shape_id]})")
                continue
            seen[shape_id] = where
            path = root / class_name / f"{shape_id}.txt"
            if not path.is_file():
                problems.append(f"{where} lists {shape_id}, but {path} does not exist")
                continue
            shapes[split].append(
                Shape(
                    split, shape_id, class_name, label_of[class_name], file_stamp(path),
                    functools.partial(read_shape, path, num_points),
                )  # fmt: skip
            )
    if problems:
        more = f"; ... and {len(problems) - SHOWN} more" if len(problems) > SHOWN else ""
        raise DataFormatError(f"{len(problems)} problems in {NAME}'s lists: " + "; ".join(problems[:SHOWN]) + more)
    return Layout(
        source="resampled", root=root, shape_names=shape_names, shapes=shapes, num_points=num_points,
        stamps=[file_stamp(names_path), *(file_stamp(p) for p in lists)],
    )  # fmt: skip
