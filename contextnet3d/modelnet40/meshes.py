"""ModelNet40's own meshes: ``<class>/{train,test}/<class>_NNNN.off``, sampled
to points on their surface by :func:`contextnet3d.sample_surface` (faces drawn
by area, uniform in each face, the face's normal).

The class names are the class folders in name order, which for the full tree
is ``modelnet40_shape_names.txt``'s order, so labels agree with the other
layouts. Each mesh is sampled with a seed made from the run's seed and its
file name: the same mesh gets the same points whatever else is in the tree.
"""

from __future__ import annotations

import functools
import zlib
from pathlib import Path

import numpy as np
import numpy.typing as npt

import contextnet3d as c3
from contextnet3d import DataFormatError
from contextnet3d.io import read_off
from contextnet3d.io.chunks import file_stamp
from contextnet3d.modelnet40.layout import SPLITS, Layout, Shape

NAME = "ModelNet40's OFF mesh tree"
#: Points sampled per mesh unless asked otherwise: as many as modelnet40_normal_resampled holds.
DEFAULT_POINTS = 10_000


def mesh_seed(mesh: Path, seed: int) -> int:
    """The sampling seed of one mesh: the run's seed and a hash of its file name."""
    return ((seed & 0xFFFF_FFFF) << 32) ^ zlib.crc32(mesh.name.encode())


def sample_mesh(mesh: Path, num_points: int, seed: int) -> npt.NDArray[np.float32]:
    """``num_points`` surface points of an OFF mesh with their face normals,
    float32 (num_points, 6).

    Raises:
        DataFormatError: the file is not a valid OFF mesh (the message names
            the line) or has no area to sample.
    """
    try:
        vertices, faces = read_off(mesh)
        xyz, normals, _ = c3.sample_surface(vertices, faces, num_points, seed=mesh_seed(mesh, seed))
    except DataFormatError:
        raise
    except ValueError as error:  # OffFormatError names file and line; sample_surface does not name the file
        text = str(error)
        raise DataFormatError(text if text.startswith(str(mesh)) else f"{mesh}: {text}") from None
    return np.hstack([xyz, normals]).astype(np.float32)


def find_meshes(root: Path, num_points: int | None = None, seed: int = 0) -> Layout:
    """The meshes of ModelNet40's tree.

    Args:
        root: the folder of class folders (``ModelNet40/``).
        num_points: points sampled per mesh (default 10,000).
        seed: the sampling seed.

    Raises:
        DataFormatError: no ``<class>/{train,test}/*.off`` under ``root``, or
            two meshes with the same id.
    """
    num_points = DEFAULT_POINTS if num_points is None else num_points
    found: dict[str, list[tuple[str, Path]]] = {split: [] for split in SPLITS}
    classes: set[str] = set()
    for class_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        for split in SPLITS:
            meshes = sorted((class_dir / split).glob("*.off")) if (class_dir / split).is_dir() else []
            found[split].extend((class_dir.name, mesh) for mesh in meshes)
            if meshes:
                classes.add(class_dir.name)
    if not classes:
        elsewhere = sorted(root.rglob("*.off"))
        hint = f" (found {len(elsewhere)} .off files outside such folders, e.g. {elsewhere[0]})" if elsewhere else ""
        raise DataFormatError(
            f"expected <class>/train/<class>_NNNN.off and <class>/test/<class>_NNNN.off in {root}: "
            f"is this {NAME}?{hint}"
        )
    shape_names = sorted(classes)
    label_of = {name: label for label, name in enumerate(shape_names)}
    seen: dict[str, Path] = {}
    shapes: dict[str, list[Shape]] = {}
    for split in SPLITS:
        shapes[split] = []
        for class_name, mesh in found[split]:
            if mesh.stem in seen:
                raise DataFormatError(f"{mesh} and {seen[mesh.stem]} have the same id {mesh.stem}; rename one")
            seen[mesh.stem] = mesh
            shapes[split].append(
                Shape(
                    split, mesh.stem, class_name, label_of[class_name], file_stamp(mesh),
                    functools.partial(sample_mesh, mesh, num_points, seed),
                )  # fmt: skip
            )
    return Layout(
        source="meshes", root=root, shape_names=shape_names, shapes=shapes, num_points=num_points,
        stamps=[], parameters={"seed": seed},
    )  # fmt: skip
