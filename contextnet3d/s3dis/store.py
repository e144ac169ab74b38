"""Reading the binary files of prepared data (``.room`` and ``.blocks``) with
numpy memory maps. The files are safetensors, written by the Rust core
(``rust/core/src/s3dis/store.rs`` documents them); their header is read and
checked there, through the safetensors library (every offset and size against
the file's length), so nothing here trusts a byte of it unchecked."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from contextnet3d import DataFormatError, _native


def read_container(
    path: str | os.PathLike[str], kind: str, *, mmap: bool = True, verify: bool = False
) -> tuple[dict[str, np.ndarray], list[tuple[str, str]]]:
    """The arrays (memory-mapped, read-only, unless ``mmap=False``) and the
    metadata lines of a ``.room`` (``kind="room"``) or ``.blocks`` file.

    Args:
        path: the file.
        kind: ``"room"`` or ``"blocks"``.
        mmap: map the arrays (default) or read them into memory.
        verify: first read every array once and compare it with the checksum
            stored at writing.

    Raises:
        DataFormatError: a damaged, cut or foreign file (the message names it
            and says to delete and re-create it).
        OSError: the file cannot be read.
    """
    path = Path(path)
    header = _native.read_prepared_header(os.fspath(path), kind)
    if verify:
        _native.verify_prepared(os.fspath(path), kind)
    arrays: dict[str, np.ndarray] = {}
    for name, dtype_text, shape_list, offset in header["arrays"]:
        dtype, shape = np.dtype(dtype_text), tuple(shape_list)
        count = int(np.prod(shape, dtype=np.int64))
        try:
            if count == 0 or not mmap:
                with path.open("rb") as f:
                    f.seek(offset)
                    raw = f.read(count * dtype.itemsize)
                if len(raw) != count * dtype.itemsize:
                    raise ValueError("cut short while being read")
                arrays[name] = np.frombuffer(raw, dtype=dtype).reshape(shape)
            else:
                arrays[name] = np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape)
        except ValueError as error:  # the file changed after its header was checked
            raise DataFormatError(
                f"{path}: changed while being opened ({error}); if no run is writing it, "
                "delete it and make it again"
            ) from None
    return arrays, [tuple(line) for line in header["meta"]]  # type: ignore[misc]
