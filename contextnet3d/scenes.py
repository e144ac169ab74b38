"""Scenes: the points of any scan (PLY, LAS/LAZ, PCD, .npy, text, S3DIS rooms).

A :class:`Scene` holds float32 points shifted to their minimum corner, the
shift done in float64 first (so a survey in UTM metres keeps millimetres),
and the float64 offset to export back to the scan's own coordinates. The
readers and writers are the Rust core's (``contextnet3d._native``); see
docs/scenes.md for what each format keeps.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Literal

import numpy as np
import numpy.typing as npt

from contextnet3d import _native

SceneFormat = Literal["s3dis", "ply", "las", "laz", "pcd", "npy", "text"]


@dataclass(frozen=True, eq=False)
class Scene:
    """One scan, shifted so that its minimum corner is the origin.

    Attributes:
        name: the file's stem, or the room folder's name.
        xyz: float32 (N, 3), original coordinates minus ``offset`` (the
            difference taken in float64, then rounded to float32).
        xy64: float64 (N, 2), original x, y minus ``offset``: block
            membership is decided on these, as for S3DIS rooms.
        offset: float64 (3,), the minimum corner: original = xyz + offset.
        rgb: uint8 (N, 3), or ``None`` where the file has no colour.
        labels: uint8 (N,), or ``None`` where the file has no labels.
        source: the file or folder read.
        format: the format it was read as.
    """

    name: str
    xyz: npt.NDArray[np.float32]
    xy64: npt.NDArray[np.float64]
    offset: npt.NDArray[np.float64]
    rgb: npt.NDArray[np.uint8] | None
    labels: npt.NDArray[np.uint8] | None
    source: Path
    format: SceneFormat

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    def __repr__(self) -> str:
        extras = [k for k, v in (("rgb", self.rgb), ("labels", self.labels)) if v is not None]
        return f"Scene({self.name!r}, {self.format}, {len(self)} points, {'+'.join(['xyz', *extras])})"

    def points64(self) -> npt.NDArray[np.float64]:
        """The points in the scan's own coordinates, float64 (N, 3): x and y
        from ``xy64`` (exact), z from the float32 ``xyz``."""
        points = np.empty((len(self), 3), dtype=np.float64)
        points[:, :2] = self.xy64
        points[:, 2] = self.xyz[:, 2]
        points += self.offset
        return points


def read_scene(path: str | os.PathLike[str]) -> Scene:
    """Reads a scan: ``.ply``, ``.las``, ``.laz``, ``.pcd``, ``.npy``,
    ``.txt`` / ``.xyz``, or an S3DIS room folder.

    Args:
        path: the file, or the room folder (``<room>/Annotations/*.txt``).

    Returns:
        The :class:`Scene`.

    Raises:
        contextnet3d.DataFormatError: the file is truncated or malformed (the
            message names the file and the element, byte offset or line).
        ValueError: an extension that is not a scene format.
        OSError: the file cannot be read.
    """
    fields = _native.read_scene(os.fspath(path))
    return Scene(
        name=fields["name"],
        xyz=fields["xyz"],
        xy64=fields["xy64"],
        offset=fields["offset"],
        rgb=fields["rgb"],
        labels=fields["labels"],
        source=Path(fields["source"]),
        format=fields["format"],
    )


@dataclass(frozen=True, eq=False)
class SceneChunk:
    """The next points of a scan, in file order.

    Attributes:
        xyz: float64 (n, 3), in the scan's own coordinates (not shifted).
        rgb: uint8 (n, 3) or ``None``.
        labels: uint8 (n,) or ``None``.
    """

    xyz: npt.NDArray[np.float64]
    rgb: npt.NDArray[np.uint8] | None
    labels: npt.NDArray[np.uint8] | None

    def __len__(self) -> int:
        return int(self.xyz.shape[0])


class SceneReader:
    """A scan's points a chunk at a time, for scans larger than memory.

    LAS/LAZ and PLY stream from the file; other formats are read whole and
    handed out in slices. Use as a context manager::

        with SceneReader("tile.laz") as reader:
            low, high = reader.bounds()
            for chunk in reader.chunks(1_000_000):
                ...

    Args:
        path: any file or folder :func:`read_scene` reads.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self._native = _native.SceneReader(os.fspath(path))
        self.path = Path(path)

    def __len__(self) -> int:
        return len(self._native)

    @property
    def format(self) -> SceneFormat:
        """The format the file is read as."""
        return self._native.format  # type: ignore[return-value]

    def bounds(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(minimum, maximum) corners in float64: from the header for LAS/LAZ,
        else by one pass over the points."""
        low, high = self._native.bounds()
        return np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)

    def read_chunk(self, max_points: int) -> SceneChunk | None:
        """The next ``max_points`` points (fewer at the end), or ``None`` at the end.

        Args:
            max_points: at most this many points (at least 1).
        """
        fields = self._native.read_chunk(max_points)
        if fields is None:
            return None
        return SceneChunk(xyz=fields["xyz"], rgb=fields["rgb"], labels=fields["labels"])

    def chunks(self, max_points: int) -> Iterator[SceneChunk]:
        """Every remaining point, ``max_points`` at a time.

        Args:
            max_points: the most points a chunk holds (at least 1).
        """
        while (chunk := self.read_chunk(max_points)) is not None:
            yield chunk

    def close(self) -> None:
        """Closes the file; later reads raise ValueError."""
        self._native.close()

    def __enter__(self) -> SceneReader:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()


def write_ply(
    path: str | os.PathLike[str],
    xyz: npt.ArrayLike,
    rgb: npt.ArrayLike | None = None,
    labels: npt.ArrayLike | None = None,
) -> None:
    """Writes points as binary little-endian PLY: ``double x y z``, ``uchar
    red green blue`` (where ``rgb`` is given) and ``uchar label`` (where
    ``labels`` are), to a temporary file renamed into place.

    Args:
        path: the ``.ply`` to write (replaced whole if it exists).
        xyz: (N, 3) points in their original coordinates (kept as float64).
        rgb: optional (N, 3) colours 0-255.
        labels: optional (N,) labels 0-255.
    """
    _native.write_ply(os.fspath(path), xyz, rgb, labels)


def write_las_with_labels(
    input: str | os.PathLike[str],
    output: str | os.PathLike[str],
    labels: npt.ArrayLike,
    *,
    chunk_points: int = 1 << 20,
) -> None:
    """Copies a LAS/LAZ file with only its classification set to ``labels``.

    The header, the VLRs and EVLRs and every other attribute of every point
    are kept; a LAZ input gives a LAZ output. Point formats 0-5 hold classes
    0-31, formats 6-10 hold 0-255.

    Args:
        input: the LAS/LAZ file the labels are for (never modified).
        output: the copy to write (atomically; must not be ``input``).
        labels: (N,) one label per point of ``input``, in file order.
        chunk_points: points copied per step (memory stays bounded by it).
    """
    _native.write_las_with_labels(os.fspath(input), os.fspath(output), labels, chunk_points=chunk_points)
