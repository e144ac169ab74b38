"""The ``shapenetcore_partanno_segmentation_benchmark_v0_normal`` layout:
``synsetoffset2category.txt`` (``Airplane\\t02691156`` lines),
``train_test_split/shuffled_{train,val,test}_file_list.json`` (entries
``shape_data/<synset>/<id>``) and ``<synset>/<id>.txt`` files of
``x y z nx ny nz part`` lines, the part a float holding a global id 0-49."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contextnet3d import DataFormatError
from contextnet3d.io.chunks import file_stamp
from contextnet3d.io.numeric_text import line_of_row, read_numeric_lines
from contextnet3d.shapenet_part.categories import CATEGORIES, CATEGORY_PARTS

NAME = "shapenetcore_partanno_segmentation_benchmark_v0_normal"
CATEGORY_FILE = "synsetoffset2category.txt"
SPLITS = ("train", "val", "test")
#: Problems listed before "... and N more".
SHOWN = 10


def split_file(split: str) -> str:
    return f"train_test_split/shuffled_{split}_file_list.json"


@dataclass(frozen=True)
class PartShape:
    """One shape of the layout.

    Attributes:
        split: ``"train"``, ``"val"`` or ``"test"``.
        synset: its category's synset offset (``02691156``).
        category: its category's name.
        category_index: the category's index in :data:`CATEGORIES`.
        shape_id: the file name without ``.txt``.
        path: its point file.
        stamp: name, size and modification time of the file.
    """

    split: str
    synset: str
    category: str
    category_index: int
    shape_id: str
    path: Path
    stamp: tuple[Any, ...]


def _expect(root: Path, name: str) -> Path:
    path = root / name
    if not path.is_file():
        raise DataFormatError(f"expected {name} in {root}: is this {NAME}?")
    return path


def read_categories(path: Path) -> dict[str, str]:
    """Synset offset -> category name, from ``synsetoffset2category.txt``."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise DataFormatError(f"{path}: not a UTF-8 text file ({error})") from None
    names: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 2:
            raise DataFormatError(f"{path}, line {number}: expected '<category>\\t<synset>', got {line!r}")
        name, synset = fields
        if name not in CATEGORY_PARTS:
            raise DataFormatError(
                f"{path}, line {number}: {name!r} is not one of ShapeNet part's 16 categories "
                f"({', '.join(CATEGORIES)})"
            )
        if synset in names:
            raise DataFormatError(f"{path}, line {number}: synset {synset} is listed twice")
        names[synset] = name
    if not names:
        raise DataFormatError(f"{path}: no categories in it")
    return names


def find_shapes(root: Path) -> tuple[dict[str, list[PartShape]], list[tuple[Any, ...]]]:
    """The shapes of every split, in the order of their lists, and the stamps
    of the list files.

    Raises:
        FileNotFoundError: ``root`` is not a folder.
        DataFormatError: a missing category or split file, a bad entry (file
            and entry named), a listed shape whose file is missing.
    """
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such folder")
    category_path = _expect(root, CATEGORY_FILE)
    category_of = read_categories(category_path)
    lists = [_expect(root, split_file(split)) for split in SPLITS]
    shapes: dict[str, list[PartShape]] = {}
    problems: list[str] = []
    seen: dict[tuple[str, str], str] = {}
    for split, list_path in zip(SPLITS, lists):
        shapes[split] = []
        try:
            entries = json.loads(list_path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise DataFormatError(f"{list_path}: not a JSON list of 'shape_data/<synset>/<id>' ({error})") from None
        if not isinstance(entries, list):
            raise DataFormatError(f"{list_path}: expected a JSON list of 'shape_data/<synset>/<id>'")
        for index, entry in enumerate(entries):
            where = f"{list_path}, entry {index}"
            fields = entry.split("/") if isinstance(entry, str) else []
            if len(fields) < 2 or not fields[-1] or not fields[-2]:
                problems.append(f"{where}: expected 'shape_data/<synset>/<id>', got {entry!r}")
                continue
            synset, shape_id = fields[-2], fields[-1]
            if synset not in category_of:
                problems.append(f"{where}: synset {synset} is not in {category_path}")
                continue
            if (synset, shape_id) in seen:
                problems.append(f"{where}: {synset}/{shape_id} is listed again (first in {seen[synset, shape_id]})")
                continue
            seen[synset, shape_id] = where
            path = root / synset / f"{shape_id}.txt"
            if not path.is_file():
                problems.append(f"{where} lists {entry}, but {path} does not exist")
                continue
            category = category_of[synset]
            shapes[split].append(
                PartShape(
                    split, synset, category, CATEGORIES.index(category), shape_id, path, tuple(file_stamp(path))
                )
            )
    if problems:
        more = f"; ... and {len(problems) - SHOWN} more" if len(problems) > SHOWN else ""
        listing = "; ".join(problems[:SHOWN])
        raise DataFormatError(f"{len(problems)} problems in {NAME}'s split lists: {listing}{more}")
    return shapes, [tuple(file_stamp(category_path)), *(tuple(file_stamp(p)) for p in lists)]


def read_shape(shape: PartShape) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8]]:
    """A shape's points (float32 (n, 6): xyz, normal) and parts (uint8 (n,),
    global ids), each part checked against its category.

    Raises:
        DataFormatError: a bad line, or a part that is not a whole number in
            the category's range (file and line named).
    """
    values = read_numeric_lines(shape.path, 7)
    parts = values[:, 6]
    allowed = CATEGORY_PARTS[shape.category]
    bad = np.flatnonzero((parts != np.round(parts)) | (parts < allowed.start) | (parts >= allowed.stop))
    if bad.size:
        row = int(bad[0])
        raise DataFormatError(
            f"{shape.path}, line {line_of_row(shape.path, row)}: part {parts[row]:g} is not one of "
            f"{shape.category}'s parts ({allowed.start}-{allowed.stop - 1})"
        )
    return np.ascontiguousarray(values[:, :6]), parts.astype(np.uint8)
