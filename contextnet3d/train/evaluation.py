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


def score_whole_rooms(
    task: Task,
    model: nn.Module,
    rooms_dir: Path,
    area: int,
    *,
    device: torch.device,
    batch_size: int,
    seed: int,
    stride: float = 0.5,
    progress: bool = False,
) -> tuple[dict[str, Any], Any]:
    """An S3DIS network scored on every original point of an area's rooms.

    Each collected room (``rooms_dir/Area_N/*.room``, ``contextnet3d prepare s3dis
    --collect``) is labelled by :func:`contextnet3d.inference.predict_scene`
    (overlapping blocks at ``stride``, probabilities averaged per point) and the
    confusion is pooled over all their points: the number a user labelling whole
    rooms gets, beside PointNet's protocol (the sampled points of the blocks).

    Args:
        task: the run's (semantic-segmentation) task.
        model: the network.
        rooms_dir: the data folder's collected rooms.
        area: the area scored (the run's test area).
        device: where the model runs.
        batch_size: passes per forward call.
        seed: seeds the blocks' shuffles.
        stride: metres between block origins.
        progress: a bar over the rooms.

    Returns:
        ``(summary, metric)`` as :func:`score`, the summary with ``rooms`` and ``points``.

    Raises:
        DataFormatError: no collected rooms of the area.
    """
    from tqdm.auto import tqdm

    from contextnet3d import DataFormatError
    from contextnet3d.inference import PredictOptions, Predictor, predict_scene
    from contextnet3d.metrics import ConfusionMatrix
    from contextnet3d.s3dis import read_room_file

    from contextnet3d.train.tasks import SemanticSegmentation

    if not isinstance(task, SemanticSegmentation):
        raise ValueError(f"--whole-rooms scores S3DIS semantic segmentation, not a {task.config.task!r} run")
    rooms = sorted((Path(rooms_dir) / f"Area_{area}").glob("*.room"))
    if not rooms:
        raise DataFormatError(
            f"{rooms_dir}: no collected rooms of Area_{area} (Area_{area}/<room>.room); run "
            f"contextnet3d prepare s3dis RAW {rooms_dir} --collect"
        )
    d = task.config.data
    predictor = Predictor.from_model(
        model, channels=d.channels, num_point=d.num_points, class_names=task.class_names, device=device,
        **task.block_frame,
    )  # fmt: skip
    options = PredictOptions(stride=stride, batch_size=batch_size, seed=seed, probabilities=False)
    was_training = model.training
    metric = ConfusionMatrix(len(task.class_names))
    points = 0
    try:
        for path in tqdm(rooms, desc="whole rooms", unit="room", disable=not progress, leave=False):
            room = read_room_file(path)
            prediction = predict_scene(predictor, room, options)
            metric.update(prediction.labels, room.label.astype("int64"))
            points += len(room)
    finally:
        model.train(was_training)
    summary = {**task.summarize(metric), "rooms": len(rooms), "points": points, "stride": stride}
    return summary, metric
