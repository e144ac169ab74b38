"""Small synthetic object datasets in the real layouts, to run the ModelNet40 and
ShapeNet part pipelines without the real data.

- :func:`write_synthetic_modelnet`: closed triangle meshes of six classes
  (``bottle``, ``chair``, ``cone``, ``cup``, ``lamp``, ``table``) built from boxes,
  cylinders and cones of random proportions, in ModelNet40's mesh tree
  ``<class>/{train,test}/<class>_NNNN.off`` (``prepare modelnet40 --from-meshes``).
- :func:`write_synthetic_shapenet_part`: part-labelled surface points with their
  normals of four categories (Airplane, Chair, Mug, Table), in
  ``shapenetcore_partanno_segmentation_benchmark_v0_normal``'s layout
  (``synsetoffset2category.txt``, the three split lists, ``<synset>/<id>.txt`` of
  ``x y z nx ny nz part`` lines, the part a global id), for ``prepare shapenet-part``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from contextnet3d.io import write_atomically
from contextnet3d.shapenet_part.categories import CATEGORY_PARTS

Mesh = tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]

# -- meshes ------------------------------------------------------------------------


def box_mesh(low: Sequence[float], high: Sequence[float]) -> Mesh:
    """An axis-aligned box as 8 vertices and 12 outward triangles."""
    (x0, y0, z0), (x1, y1, z1) = low, high
    v = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], dtype=np.float64)
    f = np.array([
        [0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6],  # bottom, top
        [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],  # y faces
        [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5],  # x faces
    ])  # fmt: skip
    return v, f


def frustum_mesh(radius_bottom: float, radius_top: float, z0: float, z1: float, segments: int = 24) -> Mesh:
    """A closed upright cylinder or cone frustum about the z axis (``radius_top`` 0 makes a cone)."""
    angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.column_stack([np.cos(angle), np.sin(angle)])
    bottom = np.column_stack([radius_bottom * ring, np.full(segments, z0)])
    top = np.column_stack([max(radius_top, 1e-4) * ring, np.full(segments, z1)])
    v = np.vstack([bottom, top, [[0, 0, z0], [0, 0, z1]]])
    k = np.arange(segments)
    n = (k + 1) % segments
    c0, c1 = 2 * segments, 2 * segments + 1
    f = np.vstack([
        np.column_stack([k, n, k + segments]), np.column_stack([n, n + segments, k + segments]),
        np.column_stack([np.full(segments, c0), n, k]), np.column_stack([np.full(segments, c1), k + segments, n + segments]),
    ])  # fmt: skip
    return v, f


def merge(meshes: Sequence[Mesh]) -> Mesh:
    vertices, faces, offset = [], [], 0
    for v, f in meshes:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.vstack(vertices), np.vstack(faces)


def _legs(rng: np.random.Generator, hx: float, hy: float, height: float, thick: float) -> list[Mesh]:
    return [
        box_mesh((sx * (hx - thick) - thick / 2, sy * (hy - thick) - thick / 2, 0), (sx * (hx - thick) + thick / 2, sy * (hy - thick) + thick / 2, height))
        for sx in (-1, 1) for sy in (-1, 1)
    ]  # fmt: skip


def _table(rng: np.random.Generator) -> Mesh:
    hx, hy, h = rng.uniform(0.5, 1.0), rng.uniform(0.3, 0.6), rng.uniform(0.5, 0.8)
    t = rng.uniform(0.03, 0.06)
    return merge([box_mesh((-hx, -hy, h - t), (hx, hy, h)), *_legs(rng, hx, hy, h - t, rng.uniform(0.04, 0.08))])


def _chair(rng: np.random.Generator) -> Mesh:
    w, seat, back = rng.uniform(0.2, 0.3), rng.uniform(0.4, 0.5), rng.uniform(0.8, 1.0)
    return merge([
        box_mesh((-w, -w, seat - 0.05), (w, w, seat)),
        box_mesh((-w, w - 0.05, seat), (w, w, back)),
        *_legs(rng, w, w, seat - 0.05, 0.04),
    ])  # fmt: skip


def _lamp(rng: np.random.Generator) -> Mesh:
    pole, shade = rng.uniform(0.6, 1.2), rng.uniform(0.15, 0.3)
    return merge([
        frustum_mesh(rng.uniform(0.12, 0.2), rng.uniform(0.12, 0.2), 0, 0.04),
        frustum_mesh(0.02, 0.02, 0.04, pole),
        frustum_mesh(shade, shade * rng.uniform(0.4, 0.7), pole, pole + rng.uniform(0.15, 0.3)),
    ])  # fmt: skip


def _cup(rng: np.random.Generator) -> Mesh:
    r, h = rng.uniform(0.3, 0.45), rng.uniform(0.6, 1.0)
    return merge([frustum_mesh(r * rng.uniform(0.75, 1.0), r, 0, h), box_mesh((r - 0.02, -0.04, h * 0.3), (r + 0.2, 0.04, h * 0.75))])


def _bottle(rng: np.random.Generator) -> Mesh:
    r, h = rng.uniform(0.15, 0.25), rng.uniform(0.8, 1.2)
    neck = rng.uniform(0.05, 0.08)
    return merge([
        frustum_mesh(r, r, 0, h * 0.6),
        frustum_mesh(r, neck, h * 0.6, h * 0.8),
        frustum_mesh(neck, neck, h * 0.8, h),
    ])  # fmt: skip


def _cone(rng: np.random.Generator) -> Mesh:
    return frustum_mesh(rng.uniform(0.3, 0.6), 0.0, 0, rng.uniform(0.6, 1.2))


#: Class name -> mesh maker.
MESH_CLASSES: dict[str, Callable[[np.random.Generator], Mesh]] = {
    "bottle": _bottle, "chair": _chair, "cone": _cone, "cup": _cup, "lamp": _lamp, "table": _table,
}  # fmt: skip


def write_off(path: Path, mesh: Mesh) -> Path:
    """An OFF file (``OFF``, counts, vertices, ``3 a b c`` faces), written atomically."""
    vertices, faces = mesh
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"]
    lines += [f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"3 {a} {b} {c}" for a, b, c in faces]
    write_atomically(path, lambda p: p.write_text("\n".join(lines) + "\n"))
    return path


def write_synthetic_modelnet(
    root: str | os.PathLike[str], *, classes: Sequence[str] = tuple(MESH_CLASSES), train_per_class: int = 8,
    test_per_class: int = 3, seed: int = 0,
) -> Path:  # fmt: skip
    """Writes ``root/<class>/{train,test}/<class>_NNNN.off`` and returns ``root``.

    Args:
        root: the tree to create (it plays ``ModelNet40/``).
        classes: any of :data:`MESH_CLASSES`.
        train_per_class, test_per_class: meshes per class and split.
        seed: every mesh is a function of (seed, class, number), yawed at random.
    """
    root = Path(root)
    unknown = sorted(set(classes) - set(MESH_CLASSES))
    if unknown:
        raise ValueError(f"unknown synthetic mesh classes {unknown}; choose from {sorted(MESH_CLASSES)}")
    for c, name in enumerate(sorted(classes)):
        number = 0
        for split, count in (("train", train_per_class), ("test", test_per_class)):
            for _ in range(count):
                number += 1
                rng = np.random.default_rng((seed, c, number))
                vertices, faces = MESH_CLASSES[name](rng)
                yaw = rng.uniform(0, 2 * np.pi)
                rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
                folder = root / name / split
                folder.mkdir(parents=True, exist_ok=True)
                write_off(folder / f"{name}_{number:04d}.off", (vertices @ rotation.T, faces))
    return root


# -- part-labelled points ---------------------------------------------------------

#: ShapeNet part's synset offsets of the categories generated here.
SYNSETS = {"Airplane": "02691156", "Chair": "03001627", "Mug": "03797390", "Table": "04379243"}


def _box_points(rng: np.random.Generator, low: Sequence[float], high: Sequence[float], n: int) -> tuple[np.ndarray, np.ndarray]:
    """n points on a box's surface (faces by area) with their outward normals."""
    low_, high_ = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    size = high_ - low_
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]] * 2)
    face = rng.choice(6, size=n, p=areas / areas.sum())
    points = low_ + rng.random((n, 3)) * size
    axis = face % 3
    upper = face >= 3
    points[np.arange(n), axis] = np.where(upper, high_[axis], low_[axis])
    normals = np.zeros((n, 3))
    normals[np.arange(n), axis] = np.where(upper, 1.0, -1.0)
    return points, normals


def _cylinder_points(rng: np.random.Generator, radius: float, z0: float, z1: float, n: int, axis: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """n points on a cylinder's side about a coordinate axis, with normals."""
    angle = rng.uniform(0, 2 * np.pi, n)
    along = rng.uniform(z0, z1, n)
    ring = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    normal = np.column_stack([np.cos(angle), np.sin(angle)])
    others = [a for a in range(3) if a != axis]
    points, normals = np.zeros((n, 3)), np.zeros((n, 3))
    points[:, others], points[:, axis] = ring, along
    normals[:, others] = normal
    return points, normals


def _part_shape(rng: np.random.Generator, category: str, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(xyz, normals, local part index) of one shape; parts are the category's in order."""
    pieces: list[tuple[tuple[np.ndarray, np.ndarray], int]] = []
    if category == "Airplane":  # body, wings, tail, engines
        length, span = rng.uniform(1.6, 2.2), rng.uniform(1.6, 2.4)
        pieces = [
            (_cylinder_points(rng, 0.12, -length / 2, length / 2, n // 3, axis=0), 0),
            (_box_points(rng, (-0.25, -span / 2, -0.02), (0.15, span / 2, 0.02), n // 3), 1),
            (_box_points(rng, (-length / 2, -0.02, 0.0), (-length / 2 + 0.25, 0.02, 0.4), n // 8), 2),
        ]
        for side in (-1, 1):
            engine = _cylinder_points(rng, 0.06, -0.2, 0.1, n // 16, axis=0)
            pieces.append(((engine[0] + np.array([0, side * span / 4, -0.1]), engine[1]), 3))
    elif category == "Chair":  # back, seat, legs, arms
        w, seat = rng.uniform(0.2, 0.3), rng.uniform(0.4, 0.5)
        pieces = [
            (_box_points(rng, (-w, w - 0.05, seat), (w, w, seat + rng.uniform(0.4, 0.6)), n // 3), 0),
            (_box_points(rng, (-w, -w, seat - 0.05), (w, w, seat), n // 3), 1),
        ]
        for sx in (-1, 1):
            for sy in (-1, 1):
                pieces.append((_box_points(rng, (sx * w - 0.02 - (sx > 0) * 0.0, sy * w - 0.02, 0), (sx * w + 0.02, sy * w + 0.02, seat - 0.05), n // 24), 2))
        if rng.random() < 0.5:
            for sx in (-1, 1):
                pieces.append((_box_points(rng, (sx * w - 0.03, -w, seat + 0.2), (sx * w + 0.03, w, seat + 0.24), n // 16), 3))
    elif category == "Mug":  # body, handle
        r, h = rng.uniform(0.3, 0.45), rng.uniform(0.6, 1.0)
        pieces = [
            (_cylinder_points(rng, r, 0, h, 3 * n // 4), 0),
            (_box_points(rng, (r, -0.04, h * 0.3), (r + 0.2, 0.04, h * 0.75), n // 4), 1),
        ]
    elif category == "Table":  # top, legs, a shelf
        hx, hy, h = rng.uniform(0.5, 1.0), rng.uniform(0.3, 0.6), rng.uniform(0.5, 0.8)
        pieces = [(_box_points(rng, (-hx, -hy, h - 0.05), (hx, hy, h), n // 2), 0)]
        for sx in (-1, 1):
            for sy in (-1, 1):
                pieces.append((_box_points(rng, (sx * (hx - 0.05) - 0.03, sy * (hy - 0.05) - 0.03, 0), (sx * (hx - 0.05) + 0.03, sy * (hy - 0.05) + 0.03, h - 0.05), n // 16), 1))
        pieces.append((_box_points(rng, (-hx + 0.05, -hy + 0.05, h * 0.3), (hx - 0.05, hy - 0.05, h * 0.3 + 0.03), n // 4), 2))
    else:
        raise ValueError(f"no synthetic part shapes of {category!r}; choose from {sorted(SYNSETS)}")
    xyz = np.concatenate([p[0] for p, _ in pieces])
    normals = np.concatenate([p[1] for p, _ in pieces])
    parts = np.concatenate([np.full(len(p[0]), k) for p, k in pieces])
    return xyz + rng.normal(0, 0.002, xyz.shape), normals, parts


def write_synthetic_shapenet_part(
    root: str | os.PathLike[str], *, categories: Sequence[str] = tuple(SYNSETS), shapes_per_split: Sequence[int] = (6, 2, 2),
    points: int = 2048, seed: int = 0,
) -> Path:  # fmt: skip
    """Writes a ShapeNet part tree and returns ``root``.

    Args:
        root: the folder to create (it plays shapenetcore_partanno_segmentation_benchmark_v0_normal).
        categories: any of :data:`SYNSETS`.
        shapes_per_split: shapes per category in train, val and test.
        points: about this many points per shape.
        seed: every shape is a function of (seed, category, number).
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    unknown = sorted(set(categories) - set(SYNSETS))
    if unknown:
        raise ValueError(f"unknown synthetic part categories {unknown}; choose from {sorted(SYNSETS)}")
    (root / "synsetoffset2category.txt").write_text("".join(f"{c}\t{SYNSETS[c]}\n" for c in categories))
    lists: dict[str, list[str]] = {"train": [], "val": [], "test": []}
    for c, category in enumerate(categories):
        synset, first = SYNSETS[category], CATEGORY_PARTS[category].start
        (root / synset).mkdir(exist_ok=True)
        number = 0
        for split, count in zip(lists, shapes_per_split):
            for _ in range(count):
                number += 1
                rng = np.random.default_rng((seed, c, number))
                xyz, normals, parts = _part_shape(rng, category, points)
                shape_id = f"synthetic_{category.lower()}_{number:04d}"
                rows = np.column_stack([xyz, normals, parts + first])
                text = "\n".join(f"{a:.6f} {b:.6f} {cc:.6f} {d:.6f} {e:.6f} {f:.6f} {int(g)}" for a, b, cc, d, e, f, g in rows)
                write_atomically(root / synset / f"{shape_id}.txt", lambda p, text=text: p.write_text(text + "\n"))
                lists[split].append(f"shape_data/{synset}/{shape_id}")
    split_dir = root / "train_test_split"
    split_dir.mkdir(exist_ok=True)
    for split, entries in lists.items():
        (split_dir / f"shuffled_{split}_file_list.json").write_text(json.dumps(entries))
    return root
