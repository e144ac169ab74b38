"""Reading the binary files of prepared data (``.room`` and ``.blocks``) with
numpy memory maps. The format is written by the Rust core
(``rust/core/src/s3dis/store.rs``, where it is documented byte by byte):
a 32-byte header, one 64-byte record per array, ``key=value`` metadata, the
arrays at 64-byte aligned offsets, and a trailer."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np

from contextnet3d import DataFormatError

MAGIC = b"C3DBIN01"
TRAILER = b"C3DEND01"


def _text(raw: bytes) -> str:
    return raw.rstrip(b"\0").decode("utf-8", "replace")


def read_container(
    path: str | os.PathLike[str], kind: str, *, mmap: bool = True
) -> tuple[dict[str, np.ndarray], list[tuple[str, str]]]:
    """The arrays (memory-mapped, read-only, unless ``mmap=False``) and the
    metadata lines of a ``.room`` (``kind="room"``) or ``.blocks`` file.

    Raises:
        DataFormatError: not such a file, or cut short.
    """
    path = Path(path)
    size = path.stat().st_size
    with path.open("rb") as f:
        fixed = f.read(32)
        if len(fixed) < 32 or fixed[:8] != MAGIC:
            raise DataFormatError(f"{path}: not a contextnet3d {kind} file (bad magic)")
        found = _text(fixed[8:16])
        if found != kind:
            raise DataFormatError(f"{path}: holds {found!r}, expected {kind!r}")
        count, meta_len, total = struct.unpack("<IIQ", fixed[16:32])
        if total != size:
            raise DataFormatError(f"{path}: {size} bytes, its header says {total} (truncated?)")
        records = f.read(64 * count)
        meta_text = f.read(meta_len).decode("utf-8", "replace")
        f.seek(size - 8)
        if f.read(8) != TRAILER:
            raise DataFormatError(f"{path}: no trailer (cut short?)")
    arrays: dict[str, np.ndarray] = {}
    for k in range(count):
        record = records[64 * k : 64 * (k + 1)]
        name, dtype = _text(record[:16]), np.dtype(_text(record[16:24]))
        ndim, _, offset = struct.unpack("<IIQ", record[24:40])
        shape = struct.unpack("<3Q", record[40:64])[:ndim]
        if int(np.prod(shape)) == 0 or not mmap:
            count_items = int(np.prod(shape))
            with path.open("rb") as f:
                f.seek(offset)
                data = np.frombuffer(f.read(count_items * dtype.itemsize), dtype=dtype)
            arrays[name] = data.reshape(shape)
        else:
            arrays[name] = np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape)
    meta = [tuple(line.split("=", 1)) for line in meta_text.splitlines() if "=" in line]
    return arrays, meta  # type: ignore[return-value]
