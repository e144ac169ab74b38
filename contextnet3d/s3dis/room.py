"""Reading raw S3DIS rooms (``Area_N/<room>/Annotations/<class>_<k>.txt``)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from contextnet3d import _native

#: The 13 classes; a label is the index into this tuple.
CLASSES: tuple[str, ...] = (
    "ceiling", "floor", "wall", "beam", "column", "window", "door",
    "table", "chair", "sofa", "bookcase", "board", "clutter",
)  # fmt: skip


class ReportEntry(NamedTuple):
    """One line that was repaired or skipped while reading.

    ``line`` is 1-based (0 for a whole file, e.g. an empty one); ``action`` is
    ``"repaired"`` or ``"skipped"``; ``text`` is the raw line with non-printable
    bytes written ``\\xNN``; ``detail`` says what was done or why it failed.
    """

    file: str
    line: int
    action: str
    text: str
    detail: str


@dataclass(frozen=True, eq=False)
class Room:
    """One room, shifted so that its minimum corner is the origin.

    Attributes:
        area: ``"Area_N"``.
        name: the room folder's name, e.g. ``"conferenceRoom_1"``.
        xyz: float32 (N, 3), raw coordinates minus ``offset``.
        offset: float64 (3,), the raw minimum corner: raw = xyz + offset.
        rgb: uint8 (N, 3).
        label: uint8 (N,), index into :data:`CLASSES`.
        report: every line repaired or skipped while reading, and every
            entry of ``Annotations/`` that was not read.
        xy64: float64 (N, 2), raw x, y minus ``offset`` computed in float64
            (PointNet's values, of which ``xyz[:, :2]`` is the rounding): the
            block grid decides membership on these (see
            :func:`contextnet3d.s3dis.room_blocks`). ``None`` where unknown (a
            room built from float32 arrays); then ``xyz`` decides.
        sources: ``(file, first point)`` per annotation file, in point order,
            so that an error about one point can name its file and line.
    """

    area: str
    name: str
    xyz: npt.NDArray[np.float32]
    offset: npt.NDArray[np.float64]
    rgb: npt.NDArray[np.uint8]
    label: npt.NDArray[np.uint8]
    report: list[ReportEntry] = field(default_factory=list)
    xy64: npt.NDArray[np.float64] | None = None
    sources: list[tuple[str, int]] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    def __repr__(self) -> str:
        return (
            f"Room({self.area}/{self.name}, {len(self)} points, "
            f"{len(self.report)} report entries)"
        )


def load_room(
    room_dir: str | os.PathLike[str],
    *,
    on_bad_line: Literal["error", "skip"] = "error",
) -> Room:
    """Reads one raw S3DIS room folder.

    Every ``Annotations/*.txt`` is read in file-name order (in parallel, by the
    Rust core); a file's class is its name before the first ``_`` (names
    outside the 13 classes, such as ``stairs``, become ``clutter``).

    Every entry of ``Annotations/`` is accounted for: a file that looks like
    an annotation file but cannot be read as one (a class name outside the 13
    and ``stairs``, ``.TXT``, a dangling symlink or loop, a FIFO, a device, a
    folder) follows ``on_bad_line``; other entries (hidden files, other names)
    are reported as not read. Only regular files are ever opened.

    The known faults of real copies are handled: a control byte is repaired
    where exactly one reading (deleting it or reading it as a space) gives six
    valid numbers; rgb written as floats (``106.000000``), CRLF line ends,
    trailing spaces, blank lines and NUL padding are accepted. Every repair is
    in ``Room.report``. The raw files are never modified.

    Args:
        room_dir: the room folder, e.g. ``.../Area_1/conferenceRoom_1``.
        on_bad_line: ``"error"`` raises :class:`contextnet3d.DataFormatError`
            (a ``ValueError``) naming the file and line of the first line with
            no valid reading (a coordinate beyond float32's range, ``1e39``,
            is one); ``"skip"`` drops such lines (and empty or unreadable
            files) and reports them.

    Raises:
        FileNotFoundError: no ``Annotations`` folder.
        DataFormatError: a bad line, an empty or unreadable file, a room with
            no points, or one wider than float32's range.
    """
    fields = _native.load_room(os.fspath(room_dir), on_bad_line=on_bad_line)
    report = [ReportEntry(*entry) for entry in fields.pop("report")]
    return Room(report=report, **fields)
