"""What a ModelNet40 source holds, whatever its layout: the class names and,
per split, the shapes with a reader for each. The readers of the three
layouts (:mod:`.resampled`, :mod:`.hdf5`, :mod:`.meshes`) build a
:class:`Layout`; :func:`contextnet3d.modelnet40.prepare_modelnet40` parses it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from contextnet3d import DataFormatError

SPLITS = ("train", "test")
Source = Literal["resampled", "hdf5", "meshes"]


@dataclass(frozen=True)
class Shape:
    """One shape of a source.

    Attributes:
        split: ``"train"`` or ``"test"``.
        shape_id: ``<class>_NNNN`` (or, for HDF5 files without their id list,
            ``<file>:<row>``).
        class_name: its class.
        label: the class's index in the layout's class names.
        stamp: what tells a rerun whether its input changed (see
            :func:`contextnet3d.io.chunks.file_stamp`).
        read: returns its points, float32 (num_points, 6): xyz and normal;
            picklable (a ``functools.partial``) where the layout's
            ``parallel`` says so.
    """

    split: str
    shape_id: str
    class_name: str
    label: int
    stamp: list[Any]
    read: Callable[[], npt.NDArray[np.float32]] = field(compare=False, repr=False)


@dataclass
class Layout:
    """A source's class names and shapes.

    Attributes:
        source: which layout it is.
        root: the folder read.
        shape_names: class names; a label is an index into them.
        shapes: per split, its shapes in the source's order.
        num_points: points kept per shape.
        stamps: stamps of the files every shape depends on (name and split lists).
        parameters: what else the points depend on (the sampling seed of meshes).
        parallel: whether the shapes' readers can run in worker processes.
    """

    source: Source
    root: Path
    shape_names: list[str]
    shapes: dict[str, list[Shape]]
    num_points: int
    stamps: list[list[Any]]
    parameters: dict[str, Any] = field(default_factory=dict)
    parallel: bool = True


def read_name_list(path: Path, what: str) -> list[tuple[int, str]]:
    """(line number, text) of every non-blank line of a list file."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise DataFormatError(f"{path}: not a UTF-8 text file of {what} ({error})") from None
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]


def read_shape_names(path: Path) -> list[str]:
    """Class names, one a line; the label of a class is its line's index."""
    names: list[str] = []
    for number, name in read_name_list(path, "class names"):
        if name in names:
            raise DataFormatError(f"{path}, line {number}: class {name!r} is listed twice")
        names.append(name)
    if not names:
        raise DataFormatError(f"{path}: no class names in it")
    return names


def check_points(path: Path, points: npt.NDArray[np.float32], num_points: int) -> npt.NDArray[np.float32]:
    """The first ``num_points`` rows of a shape, or an error naming the file
    when it holds fewer."""
    if len(points) < num_points:
        raise DataFormatError(
            f"{path}: {len(points)} points, fewer than the {num_points} asked for "
            f"(ask for at most {len(points)}: num_points / --points)"
        )
    return np.ascontiguousarray(points[:num_points], dtype=np.float32)
