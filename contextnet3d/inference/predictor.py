"""A trained segmentation network ready for inference: the model in eval mode
and what its checkpoint records about its input (channel set, points per pass,
classes)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from contextnet3d.models import build_model
from contextnet3d.train.checkpoints import load_checkpoint
from contextnet3d.train.config import S3DIS_CHANNELS

#: Channel sets that read colour.
COLOUR_CHANNELS = ("xyzrgb", "pointnet9")


class CheckpointMismatch(ValueError):
    """An input the checkpoint's network cannot take (e.g. no colour for an RGB network)."""


def resolve_device(device: str | torch.device) -> torch.device:
    """``auto`` is the first GPU when there is one, else the CPU."""
    if isinstance(device, torch.device):
        return device
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        return torch.device(device)
    except RuntimeError as error:
        raise ValueError(f"device must be auto, cpu, cuda or cuda:K, got {device!r}") from error


@dataclass(eq=False)
class Predictor:
    """A semantic-segmentation network and its input contract.

    Attributes:
        model: the network, in eval mode, on ``device``.
        channels: ``xyz``, ``xyzrgb`` or ``pointnet9``: what each pass feeds it.
        num_point: points per pass (the size it was trained on).
        class_names: one name per output class.
        device: where the model runs.
        source: the checkpoint file it came from (for messages).
        record: the checkpoint's model record as written.
        features: ``pointnet`` or ``centered``: how the training blocks were
            centred, or None where the checkpoint does not say (older ones).
        block_size: the training blocks' side in metres, or None likewise.
    """

    model: nn.Module
    channels: str
    num_point: int
    class_names: list[str]
    device: torch.device
    source: str
    record: dict[str, Any]
    features: str | None = None
    block_size: float | None = None

    @property
    def num_classes(self) -> int:
        return len(self.class_names)

    @property
    def needs_colour(self) -> bool:
        return self.channels in COLOUR_CHANNELS

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike[str], device: str | torch.device = "auto") -> Predictor:
        """Loads a checkpoint of ``contextnet3d train`` for a semantic-segmentation task.

        Args:
            path: a ``.pt`` file or a run folder (its ``checkpoints/best.pt``, else ``last.pt``).
            device: ``auto``, ``cpu``, ``cuda`` or ``cuda:K``.

        Raises:
            FileNotFoundError: no such checkpoint.
            ValueError: not a contextnet3d checkpoint, or not one of a per-point
                (semantic segmentation) network.
        """
        device = resolve_device(device)
        state = load_checkpoint(Path(path), map_location=device)
        source = state["path"]
        record = state.get("model_record")
        if not isinstance(record, dict):
            raise ValueError(f"{source} holds no model record (written by an older contextnet3d); retrain or re-save it")
        if record.get("task") != "semseg":
            raise ValueError(
                f"{source} is a {record.get('task')!r} network; predict labels points of scenes with a "
                "semantic-segmentation (semseg) checkpoint"
            )
        channels = record.get("channels", "pointnet9")
        if S3DIS_CHANNELS.get(channels) != record["in_channels"]:
            raise ValueError(f"{source}: channels {channels!r} disagree with in_channels {record['in_channels']}")
        model = build_model(
            record["name"],
            num_classes=record["num_classes"],
            in_channels=record["in_channels"],
            **record.get("options", {}),
        )
        model.load_state_dict(state["model"])
        model.to(device).eval()
        return cls(
            model=model,
            channels=channels,
            num_point=int(record["num_points"]),
            class_names=list(record["class_names"]),
            device=device,
            source=source,
            record=dict(record),
            features=record.get("features"),
            block_size=None if record.get("block_size") is None else float(record["block_size"]),
        )

    @classmethod
    def from_model(
        cls,
        model: nn.Module,
        *,
        channels: str,
        num_point: int,
        class_names: list[str],
        device: str | torch.device = "cpu",
        features: str | None = None,
        block_size: float | None = None,
    ) -> Predictor:
        """Wraps an in-memory network (tests, notebooks) with its input contract.

        Args:
            model: a network mapping (B, num_point, C) to (B, num_point, classes) logits.
            channels: ``xyz``, ``xyzrgb`` or ``pointnet9``.
            num_point: points per pass (a power of two).
            class_names: the output classes.
            device: where to run it.
            features, block_size: the training blocks' frame, when known.
        """
        if channels not in S3DIS_CHANNELS:
            raise ValueError(f"channels must be one of {list(S3DIS_CHANNELS)}, got {channels!r}")
        device = resolve_device(device)
        model.to(device).eval()
        record = {"task": "semseg", "channels": channels, "num_points": num_point, "class_names": class_names}
        return cls(model, channels, num_point, list(class_names), device, "<in-memory model>", record, features, block_size)

    def check_input(self, name: str, *, has_colour: bool) -> None:
        """Refuses an input without what the network needs.

        Args:
            name: the input's file (for the message).
            has_colour: whether the input carries per-point colour.

        Raises:
            CheckpointMismatch: naming both the input and the checkpoint.
        """
        if self.needs_colour and not has_colour:
            raise CheckpointMismatch(
                f"{name} has no colour, but the network of {self.source} was trained on {self.channels} "
                "channels, which include rgb; use a checkpoint trained with --set data.channels=xyz, "
                "or an input with colour"
            )

    @torch.inference_mode()
    def probabilities(self, points: torch.Tensor) -> torch.Tensor:
        """Class probabilities of a batch of passes.

        Args:
            points: (B, num_point, C) float32 in k-d order, on any device.

        Returns:
            (B, num_point, classes) float32 softmax, on the CPU.
        """
        logits = self.model(points.to(self.device, non_blocking=True))
        return torch.softmax(logits.float(), dim=-1).cpu()
