"""Scoring a network on a dataset: the validation pass of training and the
``contextnet3d evaluate`` command share this one loop."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.utils.data import Dataset

from contextnet3d.progress import progress_bar
from contextnet3d.train.data import EpochShardSampler, TransformedDataset, make_loader
from contextnet3d.train.distributed import World
from contextnet3d.train.precision import autocast
from contextnet3d.train.tasks import Task


def to_device(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


@torch.no_grad()
def score(
    task: Task,
    model: nn.Module,
    dataset: Dataset[dict[str, Any]],
    *,
    device: torch.device,
    precision: str,
    batch_size: int,
    workers: int,
    seed: int,
    world: World | None = None,
    progress: bool = False,
) -> tuple[dict[str, Any], Any]:
    """The task's summary and its metric object for ``model`` on ``dataset``.

    Each process scores its share (no sample twice); the metric is then summed over
    the processes, so every process returns the pooled result.
    """
    world = world or World()
    data = TransformedDataset(dataset, task.transform("val"), seed)
    sampler = EpochShardSampler(
        len(data), seed=seed, shuffle=False, drop_tail=False, num_replicas=world.size, rank=world.rank
    )
    loader = make_loader(
        data, sampler, batch_size=batch_size, workers=workers, drop_last=False,
        pin_memory=device.type == "cuda",
    )  # fmt: skip
    was_training = model.training
    model.eval()
    metric = task.new_metric(device)
    try:
        for batch in progress_bar(loader, desc="evaluate", unit="batch", enabled=progress and world.is_main, leave=False):
            batch = to_device(batch, device)
            with autocast(precision, device):
                logits = task.forward(model, batch)
            task.update_metric(metric, logits.float(), batch)
    finally:
        model.train(was_training)
    if world.distributed:
        metric.reduce_()
    return task.summarize(metric), metric


def results_stem(checkpoint_path: Path, split: str) -> Path:
    """Where ``evaluate`` writes its JSON and CSV: beside the checkpoint."""
    return checkpoint_path.with_name(f"{checkpoint_path.stem}.{split}")
