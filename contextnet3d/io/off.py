"""Object File Format (OFF) meshes, as ModelNet40 ships them.

The header is ``OFF`` then ``V F E`` on the next line; some ModelNet40 files
glue the counts onto the keyword (``OFF490 518 0``). Faces are ``k i1 .. ik``;
polygons with more than three corners are split into a fan of triangles so
that every face can go to ``sample_surface``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt


class OffFormatError(ValueError):
    """An OFF file that cannot be read; the message names file and line."""


def _content_lines(path: Path) -> list[tuple[int, str]]:
    """(1-based line number, text) of every line that is not blank or a comment."""
    with path.open("r", encoding="ascii", errors="strict") as handle:
        try:
            raw = handle.read()
        except UnicodeDecodeError as error:
            raise OffFormatError(f"{path}: not an ASCII OFF file ({error})") from None
    lines = []
    for number, line in enumerate(raw.splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if text:
            lines.append((number, text))
    return lines


def _is_vertex(line: str) -> bool:
    """Whether a line starts with 3 numbers, as a vertex line must."""
    fields = line.split()[:3]
    try:
        [float(f) for f in fields]
    except ValueError:
        return False
    return len(fields) == 3


def read_off(path: str | Path) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Reads an OFF mesh.

    Args:
        path: the ``.off`` file.

    Returns:
        ``(vertices, faces)``: float64 (V, 3) and int64 (F, 3) triangles.

    Raises:
        OffFormatError: a missing header, wrong counts, a short file or a face
            that names a vertex that does not exist; the message gives the line.
    """
    path = Path(path)
    lines = _content_lines(path)
    if not lines or not lines[0][1].startswith("OFF"):
        raise OffFormatError(f"{path}: the first line must start with 'OFF'")
    header_rest = lines[0][1][3:].split()
    body = lines[1:]
    if not header_rest:
        if not body:
            raise OffFormatError(f"{path}: no 'V F E' counts after the OFF line")
        counts_line, header_rest = body[0][0], body[0][1].split()
        body = body[1:]
    else:
        counts_line = lines[0][0]
    try:
        n_vertices, n_faces = int(header_rest[0]), int(header_rest[1])
    except (IndexError, ValueError):
        raise OffFormatError(
            f"{path}, line {counts_line}: expected 'V F E' counts, got {' '.join(header_rest)!r}"
        ) from None
    if len(body) < n_vertices + n_faces:
        raise OffFormatError(
            f"{path}: the header promises {n_vertices} vertices and {n_faces} faces "
            f"but only {len(body)} lines follow; the file is truncated"
        )
    try:
        vertices = np.array(
            [line.split()[:3] for _, line in body[:n_vertices]], dtype=np.float64
        ).reshape(n_vertices, 3)
    except ValueError:
        bad, text = next((n, line) for n, line in body[:n_vertices] if not _is_vertex(line))
        raise OffFormatError(f"{path}, line {bad}: a vertex needs 3 coordinates (numbers), got {text!r}") from None
    triangles: list[tuple[int, int, int]] = []
    for number, line in body[n_vertices : n_vertices + n_faces]:
        fields = line.split()
        try:
            k = int(fields[0])
            corners = [int(v) for v in fields[1 : 1 + k]]
        except (IndexError, ValueError):
            raise OffFormatError(f"{path}, line {number}: expected 'k i1 ... ik', got {line!r}") from None
        if k < 3 or len(corners) != k:
            raise OffFormatError(f"{path}, line {number}: a face needs k >= 3 and k indices, got {line!r}")
        if min(corners) < 0 or max(corners) >= n_vertices:
            raise OffFormatError(
                f"{path}, line {number}: face names vertex {max(corners) if max(corners) >= n_vertices else min(corners)}, "
                f"but the mesh has {n_vertices} vertices"
            )
        triangles.extend((corners[0], corners[j], corners[j + 1]) for j in range(1, k - 1))
    faces = np.array(triangles, dtype=np.int64).reshape(-1, 3)
    return vertices, faces
