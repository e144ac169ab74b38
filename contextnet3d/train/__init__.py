"""Training the paper's three tasks: typed configs (``config``), task wrappers with
their losses and metrics (``tasks``), the loop (``loop``), checkpoints, evaluation,
multi-run experiments (6-fold cross-validation, the ablation table) and torchrun
support (``distributed``)."""

from contextnet3d.train.config import ConfigError, TrainConfig, load_config, shipped_configs
from contextnet3d.train.loop import Trainer, TrainingDiverged

__all__ = ["ConfigError", "TrainConfig", "Trainer", "TrainingDiverged", "load_config", "shipped_configs"]
