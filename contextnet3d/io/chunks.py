"""Resumable building of large arrays: parse in chunks, keep finished chunks
across runs, then join them into memory-mappable ``.npy`` files.

A preparation that parses thousands of files saves every chunk of shapes it
finishes as one ``.npz`` under a work folder, with a key (a hash of the
parameters and of the inputs' names, sizes and modification times). A rerun
after a kill keeps the chunks whose key still matches and parses only the
rest; the final arrays are written once every chunk is there. Every file is
written under a temporary name and renamed (:func:`write_atomically`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contextnet3d import DataFormatError
from contextnet3d.io.atomic import write_atomically

_KEY = "chunk_key"


def file_stamp(path: Path) -> list[Any]:
    """What a rerun compares to tell whether an input changed: name, size and
    modification time (nanoseconds), as ``make`` does; cheaper than hashing
    gigabytes of text on every run."""
    info = path.stat()
    return [os.fspath(path), info.st_size, info.st_mtime_ns]


def fingerprint(*parts: Any) -> str:
    """A stable hash of JSON-serialisable values."""
    text = json.dumps(parts, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class ChunkStore:
    """Finished chunks in ``folder``, one ``<name>.npz`` each, with their key.

    Args:
        folder: the work folder (made on the first save).
    """

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def path(self, name: str) -> Path:
        return self.folder / f"{name}.npz"

    def has(self, name: str, key: str) -> bool:
        """Whether chunk ``name`` was finished with this key (a damaged or
        stale chunk counts as not finished and is made again)."""
        path = self.path(name)
        if not path.is_file():
            return False
        try:
            with np.load(path) as chunk:
                return bool(str(chunk[_KEY]) == key)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
            return False

    def save(self, name: str, key: str, arrays: dict[str, npt.NDArray[Any]]) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)

        def write(temporary: Path) -> None:
            # An open handle: given a path, np.savez would append ".npz" to the temporary's name.
            with temporary.open("wb") as handle:
                members: dict[str, Any] = {**arrays, _KEY: np.array(key)}
                np.savez(handle, **members)

        write_atomically(self.path(name), write)

    def load(self, name: str, member: str) -> npt.NDArray[Any]:
        with np.load(self.path(name)) as chunk:
            return chunk[member]

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


def join_chunks(
    store: ChunkStore,
    names: Sequence[str],
    member: str,
    target: Path,
    row_shape: tuple[int, ...],
    dtype: npt.DTypeLike,
    rows: int,
) -> None:
    """Writes ``target`` (``.npy``, ``rows`` x ``row_shape``) from array
    ``member`` of the chunks ``names``, in order, one chunk in memory at a time."""

    def write(temporary: Path) -> None:
        joined = np.lib.format.open_memmap(temporary, mode="w+", dtype=dtype, shape=(rows, *row_shape))
        start = 0
        for name in names:
            part = store.load(name, member)
            joined[start : start + len(part)] = part
            start += len(part)
        if start != rows:
            raise ValueError(f"chunks hold {start} rows of {member}, expected {rows}")
        joined.flush()
        del joined

    write_atomically(target, write)


def npy_shape(path: Path) -> tuple[int, ...] | None:
    """The shape in a ``.npy`` header, or None when the file is missing or not
    a whole ``.npy`` (its size must match the header)."""
    try:
        array = np.load(path, mmap_mode="r")
    except (OSError, ValueError, EOFError):
        return None
    return tuple(array.shape)


def read_record(path: Path) -> dict[str, Any] | None:
    """The JSON object a finished preparation leaves (``prepared.json``), or
    None when it is missing or unreadable."""
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def write_record(path: Path, record: dict[str, Any]) -> None:
    text = json.dumps(record, indent=2) + "\n"
    write_atomically(path, lambda p: p.write_text(text, encoding="utf-8"))


def raise_failures(failures: Sequence[tuple[str, Exception]], shown: int = 10) -> None:
    """Raises the shapes that failed as one error (a ``DataFormatError`` when
    all failed on their data, else ``OSError``), the first ``shown`` listed."""
    listing = "; ".join(str(error) for _, error in failures[:shown])
    more = f"; ... and {len(failures) - shown} more" if len(failures) > shown else ""
    shapes = "1 shape" if len(failures) == 1 else f"{len(failures)} shapes"
    message = f"{shapes} failed (finished chunks are kept: fix them and rerun): {listing}{more}"
    if all(isinstance(error, DataFormatError) for _, error in failures):
        raise DataFormatError(message)
    raise OSError(message)
