"""PointNet's HDF5 layout for prepared S3DIS blocks, both ways.

The layout of PointNet's ``indoor3d_sem_seg_hdf5_data``: files
``ply_data_all_K.h5`` of at most 1000 blocks, each with ``data`` float32
(B, num_point, 9) and ``label`` uint8 (B, num_point); ``room_filelist.txt``
names each block's room (``Area_1_conferenceRoom_1``), one line per block in
file order; ``all_files.txt`` lists the ``.h5`` files. Needs h5py
(``pip install 'contextnet3d[hdf5]'``).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contextnet3d.io import write_atomically
from contextnet3d.s3dis.prepare import PreparedBlocks

BLOCKS_PER_FILE = 1000


def _h5py() -> Any:
    try:
        import h5py
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise ImportError(
            "PointNet's HDF5 layout needs h5py: pip install 'contextnet3d[hdf5]'"
        ) from error
    return h5py






def export_hdf5(
    prepared: str | os.PathLike[str],
    h5_dir: str | os.PathLike[str],
    *,
    blocks_per_file: int = BLOCKS_PER_FILE,
) -> list[Path]:
    """Writes the blocks of a :func:`~contextnet3d.s3dis.prepare` output, in
    manifest order, as ``ply_data_all_K.h5`` files plus ``room_filelist.txt``
    and ``all_files.txt``. Each file is written under a temporary name and
    renamed. Returns the ``.h5`` paths."""
    h5py = _h5py()
    blocks = PreparedBlocks(prepared)
    out = Path(h5_dir)
    out.mkdir(parents=True, exist_ok=True)
    manifest = blocks.manifest
    rooms = [f"{a}_{r}" for a, r in zip(manifest["area"].to_list(), manifest["room"].to_list())]
    paths = []
    for k, start in enumerate(range(0, len(blocks), blocks_per_file)):
        stop = min(start + blocks_per_file, len(blocks))
        items = [blocks[i] for i in range(start, stop)]
        path = out / f"ply_data_all_{k}.h5"
        # The items are float32 and uint8 already: stacking is the only copy.
        data, label = np.stack([x for x, _ in items]), np.stack([y for _, y in items])

        def write_h5(temporary: Path, data: np.ndarray = data, label: np.ndarray = label) -> None:
            with h5py.File(temporary, "w") as f:
                f.create_dataset("data", data=data, compression="gzip", compression_opts=1)
                f.create_dataset("label", data=label, compression="gzip", compression_opts=1)

        write_atomically(path, write_h5)
        paths.append(path)
    for name, lines in (("room_filelist.txt", rooms), ("all_files.txt", [p.name for p in paths])):
        text = "".join(f"{line}\n" for line in lines)
        write_atomically(out / name, lambda temporary: temporary.write_text(text))
    return paths


@dataclass(frozen=True, eq=False)
class HDF5Blocks:
    """Blocks read from PointNet's HDF5 layout.

    Attributes:
        features: float32 (B, num_point, 9).
        labels: uint8 (B, num_point).
        rooms: (B,) room of each block, e.g. ``"Area_1_conferenceRoom_1"``.
    """

    features: npt.NDArray[np.float32]
    labels: npt.NDArray[np.uint8]
    rooms: list[str]

    def __len__(self) -> int:
        return int(self.features.shape[0])

    def area_mask(self, area: int) -> npt.NDArray[np.bool_]:
        """Blocks of Area ``area`` (PointNet's 6-fold rule: the room name
        contains ``Area_k``; matched as a whole number, so Area_1 is not Area_10)."""
        pattern = re.compile(rf"Area_{area}(?!\d)")
        return np.array([bool(pattern.search(room)) for room in self.rooms])


def import_hdf5(h5_dir: str | os.PathLike[str]) -> HDF5Blocks:
    """Reads ``ply_data_all_K.h5`` (K in numeric order) and
    ``room_filelist.txt`` from ``h5_dir``, e.g. PointNet's released
    ``indoor3d_sem_seg_hdf5_data``.

    Raises:
        FileNotFoundError: no ``ply_data_all_*.h5`` or no ``room_filelist.txt``.
        ValueError: the room list and the blocks disagree in number.
    """
    h5py = _h5py()
    folder = Path(h5_dir)
    files = sorted(folder.glob("ply_data_all_*.h5"), key=lambda p: int(re.findall(r"\d+", p.stem)[-1]))
    if not files:
        raise FileNotFoundError(f"no ply_data_all_*.h5 files in {folder}")
    data, label = [], []
    for path in files:
        with h5py.File(path, "r") as f:
            data.append(np.asarray(f["data"], dtype=np.float32))
            label.append(np.asarray(f["label"]).astype(np.uint8))
    features, labels = np.concatenate(data), np.concatenate(label)
    room_list = folder / "room_filelist.txt"
    if not room_list.is_file():
        raise FileNotFoundError(f"{room_list} is missing: it names the room of every block")
    rooms = [line.strip() for line in room_list.read_text().splitlines() if line.strip()]
    if len(rooms) != len(features):
        raise ValueError(f"{room_list} names {len(rooms)} blocks but the .h5 files hold {len(features)}")
    return HDF5Blocks(features=features, labels=labels, rooms=rooms)
