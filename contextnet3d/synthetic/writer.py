"""Synthetic rooms written in S3DIS's raw layout: ``root/Area_N/<room>/<room>.txt``
(every point) and ``root/Area_N/<room>/Annotations/<class>_<k>.txt`` (one file per
instance), ``x y z r g b`` lines with millimetre precision, as in
Stanford3dDataset_v1.2_Aligned_Version."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import polars as pl

from contextnet3d.io import write_atomically
from contextnet3d.s3dis.room import CLASSES
from contextnet3d.synthetic.indoor import ROOM_KINDS, generate_room


def write_points(path: Path, xyz: np.ndarray, rgb: np.ndarray) -> None:
    """``x y z r g b`` lines, coordinates in millimetres, written atomically."""
    # Integers in millimetres, formatted by polars (fast), written as metres.
    mm = np.round(xyz * 1000.0).astype(np.int64)
    columns = {}
    for axis, name in enumerate("xyz"):
        v = mm[:, axis]
        sign = pl.Series(np.where(v < 0, "-", ""))
        a = np.abs(v)
        columns[name] = sign + pl.Series(a // 1000).cast(pl.Utf8) + "." + pl.Series(a % 1000).cast(pl.Utf8).str.zfill(3)
    for axis, name in enumerate("rgb"):
        columns[name] = pl.Series(rgb[:, axis].astype(np.int64)).cast(pl.Utf8)
    frame = pl.DataFrame(columns)
    lines = frame.select(pl.concat_str(list(columns), separator=" ")).to_series()
    text = "\n".join(lines.to_list()) + "\n"
    write_atomically(path, lambda p: p.write_text(text))


def room_kinds(rng: np.random.Generator, count: int) -> list[str]:
    """``count`` room kinds: one of each first (an area then holds every layout),
    then drawn by :data:`ROOM_KINDS`' chances."""
    kinds = list(ROOM_KINDS)
    first = [kinds[i % len(kinds)] for i in range(min(count, len(kinds)))]
    rest = rng.choice(kinds, size=max(0, count - len(kinds)), p=list(ROOM_KINDS.values())).tolist()
    return first + rest


def write_synthetic_s3dis(
    root: str | os.PathLike[str],
    *,
    areas: Sequence[int] = (1, 2, 3),
    rooms_per_area: int = 3,
    seed: int = 0,
    density: float = 600.0,
    progress: bool = False,
) -> Path:
    """Writes synthetic rooms in S3DIS's raw layout and returns ``root``.

    Room ``k`` of Area ``a`` is ``<kind>_<n>`` (``office_1``, ``conferenceRoom_1``,
    ``lounge_1``...), a function of (seed, a, k) alone: the same arguments write the
    same bytes. Files are written atomically; an existing room folder is rewritten.

    Args:
        root: the dataset folder to create (it plays Stanford3dDataset_v1.2_Aligned_Version).
        areas: area numbers (1-6, as S3DIS's folds expect).
        rooms_per_area: rooms in each area (3 or more hold every room kind).
        seed: the generator's seed.
        density: building-surface points per square metre (a room holds about
            100 x density points).
        progress: a tqdm bar over the rooms.
    """
    from tqdm.auto import tqdm

    bad_areas = [a for a in areas if not 1 <= a <= 6]
    if bad_areas or not areas:
        raise ValueError(f"areas must be S3DIS area numbers 1-6, got {list(areas)}")
    if rooms_per_area < 1:
        raise ValueError(f"rooms_per_area must be >= 1, got {rooms_per_area}")
    if not density > 0:
        raise ValueError(f"density must be > 0 points per square metre, got {density}")
    root = Path(root)
    jobs = []
    for area in areas:
        kinds = room_kinds(np.random.default_rng((seed, area)), rooms_per_area)
        counts: dict[str, int] = {}
        for k, kind in enumerate(kinds, start=1):
            counts[kind] = counts.get(kind, 0) + 1
            jobs.append((area, k, f"{kind}_{counts[kind]}", kind))
    for area, k, name, kind in tqdm(jobs, desc="synthetic rooms", unit="room", disable=not progress):
        room = generate_room(np.random.default_rng((seed, area, k)), kind, density=density)
        folder = root / f"Area_{area}" / name
        annotations = folder / "Annotations"
        annotations.mkdir(parents=True, exist_ok=True)
        # Shift so the room's minimum corner sits at a small positive offset, as
        # the real rooms sit at arbitrary coordinates.
        xyz = room["xyz"] - room["xyz"].min(axis=0) + np.array([1.0 + area, 2.0 + k, 0.5])
        seen: dict[str, int] = {}
        for instance in np.unique(room["instance"]):
            mask = room["instance"] == instance
            name_of_class = CLASSES[int(room["instance_class"][instance])]
            seen[name_of_class] = seen.get(name_of_class, 0) + 1
            write_points(annotations / f"{name_of_class}_{seen[name_of_class]}.txt", xyz[mask], room["rgb"][mask])
        write_points(folder / f"{name}.txt", xyz, room["rgb"])
    return root
