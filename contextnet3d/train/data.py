"""Loaders of a training run: samples transformed in the loader workers from a
generator that depends on (seed, epoch, index) alone, and samplers that shard an
epoch over the processes and can start part-way through it (a resumed run)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from contextnet3d import set_num_threads
from contextnet3d.transforms import Compose, sample_rng


class TransformedDataset(Dataset[dict[str, Any]]):
    """``transform(base[i], rng(seed, epoch, i))``: reproducible whatever the number
    of workers or processes, and the same again when a run resumes.

    Args:
        base: untransformed samples.
        transform: the sample pipeline (augmentation, k-d order).
        seed: the run's seed.
    """

    def __init__(self, base: Dataset[dict[str, Any]], transform: Compose, seed: int) -> None:
        self.base, self.transform, self.seed, self.epoch = base, transform, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch
        if hasattr(self.base, "set_epoch"):
            self.base.set_epoch(epoch)

    def __len__(self) -> int:
        return len(self.base)  # type: ignore[arg-type]

    def __getitem__(self, i: int) -> dict[str, Any]:
        return self.transform(self.base[i], sample_rng(self.seed, self.epoch, i))


class EpochShardSampler(Sampler[int]):
    """One epoch's indices for one process: a permutation drawn from (seed, epoch)
    (or the plain order, ``shuffle=False``), cut to a multiple of ``num_replicas``
    when ``drop_tail`` (so every process takes as many steps), rank ``rank`` taking
    every ``num_replicas``-th index. ``set_epoch(epoch, start)`` skips the first
    ``start`` indices of this process's share.

    Unlike ``torch.utils.data.DistributedSampler`` it never pads a share with
    repeated samples (validation would count them twice) and it can start
    part-way through an epoch.
    """

    def __init__(
        self, length: int, *, seed: int, shuffle: bool = True, drop_tail: bool = True,
        num_replicas: int = 1, rank: int = 0,
    ) -> None:  # fmt: skip
        self.length, self.seed, self.shuffle, self.drop_tail = length, seed, shuffle, drop_tail
        self.num_replicas, self.rank = num_replicas, rank
        self.epoch, self.start = 0, 0

    def set_epoch(self, epoch: int, start: int = 0) -> None:
        self.epoch, self.start = epoch, start

    def _share(self) -> np.ndarray:
        order = (
            np.random.default_rng((self.seed, self.epoch, 11)).permutation(self.length)
            if self.shuffle
            else np.arange(self.length)
        )
        end = self.length - self.length % self.num_replicas if self.drop_tail else self.length
        return order[self.rank : end : self.num_replicas]

    def __len__(self) -> int:
        # The share's size is arithmetic: no permutation drawn to count it.
        end = self.length - self.length % self.num_replicas if self.drop_tail else self.length
        share = len(range(self.rank, end, self.num_replicas))
        return max(0, share - self.start)

    def __iter__(self) -> Iterator[int]:
        return iter(self._share()[self.start :].tolist())


def _worker_init(_: int) -> None:
    # Each worker prepares one sample at a time: more threads per worker only
    # oversubscribe the cores the training step needs.
    torch.set_num_threads(1)
    set_num_threads(1)


def make_loader(
    dataset: TransformedDataset, sampler: Sampler[int], *, batch_size: int, workers: int,
    drop_last: bool, pin_memory: bool,
) -> DataLoader[dict[str, Any]]:  # fmt: skip
    return DataLoader(
        dataset,
        batch_size=batch_size,
        sampler=sampler,
        num_workers=workers,
        drop_last=drop_last,
        pin_memory=pin_memory,
        worker_init_fn=_worker_init if workers > 0 else None,
        # A generator of its own: creating the loader's iterator then draws nothing
        # from the global torch generator, whose state (dropout) checkpoints restore.
        generator=torch.Generator().manual_seed(0),
        persistent_workers=False,
    )
