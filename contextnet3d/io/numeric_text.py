"""Text files of numbers, one point per line (ModelNet40's ``x,y,z,nx,ny,nz``,
ShapeNet part's ``x y z nx ny nz part``).

numpy's C parser reads a good file; only when it fails is the file scanned
line by line, to name the first bad line instead of numpy's row count (which
skips blank lines, so it is not the line a user opens in an editor).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import numpy.typing as npt

from contextnet3d import DataFormatError

FLOAT32_MAX = float(np.finfo(np.float32).max)


def _describe(delimiter: str | None) -> str:
    return "whitespace" if delimiter is None else repr(delimiter)


def _fields(line: str, delimiter: str | None) -> list[str]:
    return line.split(delimiter) if delimiter is not None else line.split()


def _first_bad_line(path: Path, columns: int, delimiter: str | None, max_rows: int | None) -> str:
    """The message for the first line that is not ``columns`` finite numbers."""
    rows = 0
    with path.open("r", encoding="utf-8", errors="replace") as handle:
        for number, line in enumerate(handle, start=1):
            text = line.strip()
            if not text:
                continue
            fields = [f.strip() for f in _fields(text, delimiter)]
            try:
                values = [float(f) for f in fields]
            except ValueError:
                values = None
            # float32 is what is kept: a value beyond its range would become inf.
            if values is None or len(values) != columns or not all(abs(v) <= FLOAT32_MAX for v in values):
                return (
                    f"{path}, line {number}: expected {columns} finite float32 numbers separated by "
                    f"{_describe(delimiter)}, got {text[:120]!r}"
                )
            rows += 1
            if max_rows is not None and rows >= max_rows:
                break
    return f"{path}: cannot be read as {columns} numbers a line"


def line_of_row(path: str | Path, row: int) -> int:
    """The 1-based line number of data row ``row`` (blank lines are not rows)."""
    rows = -1
    with Path(path).open("r", encoding="utf-8", errors="replace") as handle:
        for number, line in enumerate(handle, start=1):
            if line.strip():
                rows += 1
                if rows == row:
                    return number
    raise IndexError(f"{path} has no data row {row}")


def read_numeric_lines(
    path: str | Path, columns: int, *, delimiter: str | None = None, max_rows: int | None = None
) -> npt.NDArray[np.float32]:
    """Reads a file of ``columns`` numbers a line.

    Args:
        path: the text file.
        columns: how many numbers every line holds.
        delimiter: the separator (``","``), or None for any whitespace.
        max_rows: read only the first this many data lines (None: all).

    Returns:
        float32 (rows, columns); blank lines are skipped.

    Raises:
        DataFormatError: a line that is not ``columns`` finite numbers (the
            message names the file and line), or a file with no data line.
        OSError: the file cannot be read.
    """
    path = Path(path)
    try:
        with warnings.catch_warnings():
            # An empty file is reported below as an error, not by numpy's warning.
            warnings.simplefilter("ignore", UserWarning)
            values = np.loadtxt(
                path, dtype=np.float32, delimiter=delimiter, comments=None, ndmin=2, max_rows=max_rows,
                encoding="utf-8",
            )  # fmt: skip
    except ValueError:  # also UnicodeDecodeError
        raise DataFormatError(_first_bad_line(path, columns, delimiter, max_rows)) from None
    if values.shape[0] == 0:
        raise DataFormatError(f"{path}: no data lines (an empty file?)")
    if values.shape[1] != columns or not np.isfinite(values).all():
        raise DataFormatError(_first_bad_line(path, columns, delimiter, max_rows))
    return values
