"""S3DIS as torch datasets: the prepared grid blocks of some areas, or fresh random
blocks drawn from the collected rooms every epoch.

Neither loads the dataset into memory. Grid blocks are read from the memory-mapped
shards, and only a few shards are kept mapped at a time (a mapping's touched pages
count towards the process's resident memory, so keeping every shard of an epoch
mapped would grow it to the size of the dataset). Random blocks keep a few rooms
at a time, and :class:`RoomWindowSampler` visits the rooms a few at a time so a
worker does not reload a room for every block.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import polars as pl
import torch
from torch.utils.data import Dataset, Sampler

from contextnet3d import DataFormatError
from contextnet3d.blocks import BlockOptions
from contextnet3d.s3dis.blocks import Blocks, RandomBlockSampler
from contextnet3d.s3dis.prepare import MANIFEST, load_manifest, read_room_file, read_shard
from contextnet3d.s3dis.room import CLASSES

#: Input channels of each channel set, as slices of PointNet's 9: the block-centred
#: xyz (the paper's XYZ row), with rgb, or all nine.
CHANNEL_SLICES = {"xyz": slice(0, 3), "xyzrgb": slice(0, 6), "pointnet9": slice(0, 9)}
#: Shards (or rooms) a dataset keeps open at once in each process.
OPEN_AT_ONCE = 8

K = TypeVar("K")
V = TypeVar("V")


def fold_areas(test_area: int, split: str) -> list[int]:
    """The areas of a 6-fold split: ``test`` is Area ``test_area``, ``train`` the others."""
    if not 1 <= test_area <= 6:
        raise ValueError(f"test_area must be 1..6, got {test_area}")
    if split == "test":
        return [test_area]
    if split == "train":
        return [a for a in range(1, 7) if a != test_area]
    raise ValueError(f"split must be 'train' or 'test', got {split!r}")


class _Recent(OrderedDict[K, V]):
    """The ``limit`` most recently used entries."""

    def __init__(self, limit: int) -> None:
        super().__init__()
        self.limit = limit

    def get_or_open(self, key: K, open_: Callable[[K], V]) -> V:
        if key in self:
            self.move_to_end(key)
            return self[key]
        value = open_(key)
        self[key] = value
        while len(self) > self.limit:
            self.popitem(last=False)
        return value


def _select_channels(channels: str) -> slice:
    if channels not in CHANNEL_SLICES:
        raise ValueError(f"channels must be one of {list(CHANNEL_SLICES)}, got {channels!r}")
    return CHANNEL_SLICES[channels]


#: The label of a point without one (``prepare scenes`` of an unlabelled scan):
#: left out of the loss, the class counts and the scores.
NO_LABEL = 255


def area_names(areas: Sequence[int | str]) -> list[str]:
    """Manifest area names: a number k is ``Area_k``, a name is itself."""
    return [f"Area_{a}" if isinstance(a, int) else str(a) for a in areas]


def split_areas(prepared: str | os.PathLike[str], test_areas: Sequence[str]) -> tuple[list[str], list[str]]:
    """``(train, test)`` area names of a prepared folder: ``test_areas`` held out,
    every other area of its manifest trains.

    Raises:
        DataFormatError: a held-out area the manifest does not hold, or none left to train.
    """
    root = Path(prepared)
    if not (root / MANIFEST).is_file():
        raise DataFormatError(f"{root}: no {MANIFEST}; prepare the data first (contextnet3d prepare scenes INPUT {root})")
    found = sorted(set(load_manifest(root)["area"].to_list()))
    missing = [a for a in test_areas if a not in found]
    if missing:
        raise DataFormatError(f"{root}: data.test_areas names {missing}, which {MANIFEST} does not hold (it holds {found})")
    train = [a for a in found if a not in test_areas]
    if not train:
        raise DataFormatError(f"{root}: data.test_areas holds out every area ({found}); leave at least one to train on")
    return train, list(test_areas)


class S3DISBlocks(Dataset[dict[str, Any]]):
    """The grid blocks of a prepared folder (``contextnet3d prepare s3dis`` or
    ``prepare scenes``) in some areas.

    Item ``i`` is ``{"points": float32 (num_point, C), "labels": int64 (num_point,)}``,
    writable copies of the block's rows, with C = 3, 6 or 9 by ``channels``.

    Args:
        prepared: the folder holding ``manifest.parquet`` and the shards.
        areas: areas to include: S3DIS area numbers (:func:`fold_areas` for a
            fold) or manifest area names (:func:`split_areas`).
        channels: ``xyz``, ``xyzrgb`` or ``pointnet9``.
        num_classes: classes of the labels (S3DIS's 13 by default); label
            ``NO_LABEL`` (255) means a point without one.
    """

    def __init__(
        self, prepared: str | os.PathLike[str], areas: Sequence[int | str], *, channels: str = "pointnet9",
        num_classes: int = len(CLASSES),
    ) -> None:  # fmt: skip
        self.root = Path(prepared)
        self.num_classes = num_classes
        if not (self.root / MANIFEST).is_file():
            raise DataFormatError(
                f"{self.root}: no {MANIFEST}; prepare S3DIS first "
                f"(contextnet3d prepare s3dis RAW {self.root})"
            )
        manifest = load_manifest(self.root)
        wanted = area_names(areas)
        self.manifest = manifest.filter(pl.col("area").is_in(wanted))
        if self.manifest.height == 0:
            found = sorted(set(manifest["area"].to_list()))
            raise DataFormatError(
                f"{self.root}: no blocks of {', '.join(wanted)} in {MANIFEST} "
                f"(it holds {found}); prepare those areas, or choose another data.test_area "
                "(data.test_areas for areas not named Area_N)"
            )
        self.channels = _select_channels(channels)
        self._shard = self.manifest["shard"].to_list()
        self._row = self.manifest["row"].to_numpy()
        self._open: _Recent[str, Blocks] = _Recent(OPEN_AT_ONCE)
        # Checksums are verified the first time this process opens a shard; a
        # shard opened again after leaving the few kept open is trusted.
        self._verified: set[str] = set()

    def __len__(self) -> int:
        return self.manifest.height

    def _read(self, name: str) -> Blocks:
        blocks = read_shard(self.root / name, verify=name not in self._verified)
        self._verified.add(name)
        return blocks

    def __getitem__(self, i: int) -> dict[str, Any]:
        blocks = self._open.get_or_open(self._shard[i], self._read)
        row = int(self._row[i])
        return {
            "points": np.array(blocks.features[row, :, self.channels]),
            "labels": blocks.labels[row].astype(np.int64),
        }

    def label_counts(self) -> np.ndarray:
        """Points per class over every block (for class weights); points without
        a label (255) are not counted.

        Raises:
            DataFormatError: a label past the classes (naming the shard).
        """
        counts = np.zeros(self.num_classes, np.int64)
        for name, rows in self.manifest.group_by("shard", maintain_order=True).agg(pl.col("row")).iter_rows():
            labels = self._read(name).labels[np.asarray(rows)]
            found = np.bincount(labels.ravel(), minlength=NO_LABEL + 1)
            beyond = np.flatnonzero(found[self.num_classes : NO_LABEL]) + self.num_classes
            if len(beyond):
                raise DataFormatError(
                    f"{self.root / name}: labels {beyond.tolist()[:8]} are past the {self.num_classes} classes "
                    "(label 255 alone means no label); name every class in data.classes, in label order"
                )
            counts += found[: self.num_classes]
        return counts


class S3DISRandomBlocks(Dataset[dict[str, Any]]):
    """Fresh random blocks from collected rooms (``contextnet3d prepare s3dis --collect``)
    every epoch, through the native ``RandomBlockSampler`` (each room indexed once
    per process).

    Room ``r`` gives ``ceil(coverage x points_r / num_point)`` blocks an epoch; item
    ``i`` is one block of its room, drawn from a seed that depends on (seed, epoch,
    i) alone, so an epoch is the same whatever the worker count. Use with
    :class:`RoomWindowSampler` (a few rooms at a time) to keep loading cheap.

    Args:
        collected: the folder holding ``Area_N/<room>.room``.
        areas: area numbers to include.
        channels: ``xyz``, ``xyzrgb`` or ``pointnet9``.
        num_point: points per block.
        block_size: block side in metres.
        coverage: blocks per room and epoch, in units of points / num_point.
        seed: the run's seed.
    """

    classes = CLASSES
    num_classes = len(CLASSES)

    def __init__(
        self,
        collected: str | os.PathLike[str],
        areas: Sequence[int],
        *,
        channels: str = "pointnet9",
        num_point: int = 4096,
        block_size: float = 1.0,
        coverage: float = 1.0,
        seed: int = 0,
    ) -> None:
        self.root = Path(collected)
        self.rooms = sorted(
            path for a in areas for path in (self.root / f"Area_{a}").glob("*.room")
        )
        if not self.rooms:
            raise DataFormatError(
                f"{self.root}: no collected rooms (Area_N/<room>.room) of Area "
                f"{', '.join(map(str, areas))}; run contextnet3d prepare s3dis RAW {self.root} --collect "
                "(random training blocks are drawn from a data folder's rooms/)"
            )
        self.channels = _select_channels(channels)
        self.num_point, self.block_size, self.seed = num_point, block_size, seed
        points = np.array([self._point_count(p) for p in self.rooms], dtype=np.int64)
        self.blocks_per_room = np.maximum(1, np.ceil(coverage * points / num_point)).astype(np.int64)
        self.starts = np.concatenate([[0], np.cumsum(self.blocks_per_room)])
        self.epoch = 0
        self._open: _Recent[int, RandomBlockSampler] = _Recent(OPEN_AT_ONCE)

    @staticmethod
    def _point_count(path: Path) -> int:
        from contextnet3d.s3dis.store import read_container

        arrays, _ = read_container(path, "room")
        return int(arrays["xyz"].shape[0])

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return int(self.starts[-1])

    def room_of(self, i: int) -> int:
        return int(np.searchsorted(self.starts, i, side="right") - 1)

    def _sampler(self, r: int) -> RandomBlockSampler:
        # The room's cell index is built once per room and process, then every
        # block of the room drawn from it (not rebuilt per block).
        room = read_room_file(self.rooms[r])
        return RandomBlockSampler(room, BlockOptions(block_size=self.block_size, num_point=self.num_point))

    def __getitem__(self, i: int) -> dict[str, Any]:
        r = self.room_of(i)
        sampler = self._open.get_or_open(r, self._sampler)
        seed = int(np.random.SeedSequence((self.seed, self.epoch, i)).generate_state(1, np.uint64)[0] >> 1)
        blocks = sampler.draw(1, seed)
        return {
            "points": np.array(blocks.features[0, :, self.channels]),
            "labels": blocks.labels[0].astype(np.int64),
        }


class RoomWindowSampler(Sampler[int]):
    """Visits the rooms of a :class:`S3DISRandomBlocks` in a shuffled order, ``window``
    rooms at a time, the blocks of a window shuffled together: batches mix several
    rooms while each worker holds only a few rooms at once. Sharded across
    ``num_replicas`` processes (rank ``rank`` takes every ``num_replicas``-th index,
    the tail cut so every rank has the same count); ``start`` skips the first
    indices of this rank's share (a resumed epoch)."""

    def __init__(
        self, dataset: S3DISRandomBlocks, *, seed: int, window: int = 4,
        num_replicas: int = 1, rank: int = 0,
    ) -> None:  # fmt: skip
        self.dataset, self.seed, self.window = dataset, seed, window
        self.num_replicas, self.rank = num_replicas, rank
        self.epoch, self.start = 0, 0

    def set_epoch(self, epoch: int, start: int = 0) -> None:
        self.epoch, self.start = epoch, start

    def _order(self) -> np.ndarray:
        rng = np.random.default_rng((self.seed, self.epoch, 7))
        rooms = rng.permutation(len(self.dataset.rooms))
        starts, counts = self.dataset.starts, self.dataset.blocks_per_room
        order = []
        for w in range(0, len(rooms), self.window):
            chunk = np.concatenate([np.arange(starts[r], starts[r] + counts[r]) for r in rooms[w : w + self.window]])
            order.append(rng.permutation(chunk))
        full = np.concatenate(order)
        per_rank = len(full) // self.num_replicas
        return full[self.rank : per_rank * self.num_replicas : self.num_replicas]

    def __len__(self) -> int:
        return len(self.dataset) // self.num_replicas - self.start

    def __iter__(self) -> Iterator[int]:
        return iter(self._order()[self.start :].tolist())


def class_weights(counts: np.ndarray) -> torch.Tensor:
    """Inverse square-root frequency weights, mean 1 over the classes present
    (absent classes weigh 0: they cannot be learned from this data)."""
    counts = np.asarray(counts, dtype=np.float64)
    weights = np.where(counts > 0, 1.0 / np.sqrt(np.maximum(counts, 1)), 0.0)
    present = weights > 0
    weights[present] /= weights[present].mean()
    return torch.tensor(weights, dtype=torch.float32)


__all__ = [
    "CHANNEL_SLICES",
    "NO_LABEL",
    "RoomWindowSampler",
    "S3DISBlocks",
    "S3DISRandomBlocks",
    "area_names",
    "class_weights",
    "fold_areas",
    "split_areas",
]
