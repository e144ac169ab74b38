"""Training the paper's three tasks: typed configs (``config``), task wrappers with
their losses and metrics (``tasks``), the loop (``loop``), checkpoints, evaluation,
multi-run experiments (6-fold cross-validation, the ablation table) and torchrun
support (``distributed``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from contextnet3d.train.config import ConfigError, TrainConfig, load_config, shipped_configs

if TYPE_CHECKING:
    from contextnet3d.train.loop import Trainer, TrainingDiverged

__all__ = ["ConfigError", "TrainConfig", "Trainer", "TrainingDiverged", "load_config", "shipped_configs"]


def __getattr__(name: str) -> Any:
    # The loop imports torch (seconds): loaded on first use, so that every
    # `contextnet3d` command, whose parser lists the shipped configs, starts
    # without it (`prepare`, `--version`, an argument error).
    if name in ("Trainer", "TrainingDiverged"):
        from contextnet3d.train import loop

        return getattr(loop, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
