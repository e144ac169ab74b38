"""The three tasks of the paper as thin wrappers: each knows its datasets, the
network's input and output sizes, its loss, how logits become predictions and which
metrics score them. The training loop and ``evaluate`` see only this interface.

A batch is the default collation of the samples of ``contextnet3d.transforms``:
``points`` (B, N, C) float32 in k-d order, ``labels`` (B, N) int64 for segmentation,
``label`` (B,) for classification, ``category`` (B,) for part segmentation.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.utils.data import Dataset

from contextnet3d.metrics import ConfusionMatrix, PartSegmentationIoU
from contextnet3d.models import build_model
from contextnet3d.s3dis.dataset import NO_LABEL
from contextnet3d.train.config import S3DIS_CHANNELS, ConfigError, TrainConfig
from contextnet3d.transforms import Compose, evaluation_pipeline, training_pipeline


class Task(ABC):
    """What the loop needs to know about one task.

    Args:
        config: the run's config.
        data_dir: the prepared dataset folder.
    """

    #: The validation metric that picks ``best.pt`` (higher is better).
    main_metric: str
    #: The target of a point the loss and the scores leave out, or None.
    ignore_label: int | None = None

    def __init__(self, config: TrainConfig, data_dir: Path) -> None:
        self.config, self.data_dir = config, Path(data_dir)

    # -- data ---------------------------------------------------------------
    @abstractmethod
    def dataset(self, split: str) -> Dataset[dict[str, Any]]:
        """The untransformed samples of ``split`` (``train`` or ``val``)."""

    @property
    @abstractmethod
    def class_names(self) -> list[str]: ...

    @property
    @abstractmethod
    def in_channels(self) -> int: ...

    def transform(self, split: str) -> Compose:
        """Training augmentation then k-d order, or (``val``) resampling and k-d order."""
        n = self.config.data.num_points
        if split != "train":
            return evaluation_pipeline(n)
        a = self.config.augment
        return training_pipeline(
            n,
            rotate=None if a.rotate == "none" else a.rotate,
            normals=self.in_channels == 6 and self.config.task != "semseg",
            scale=None if (a.scale_low, a.scale_high) == (1.0, 1.0) else (a.scale_low, a.scale_high),
            jitter=(a.jitter_sigma, a.jitter_clip) if a.jitter_sigma > 0 else None,
        )

    # -- model --------------------------------------------------------------
    def build_model(self) -> nn.Module:
        return build_model(
            self.config.model.name,
            num_classes=len(self.class_names),
            in_channels=self.in_channels,
            **self._model_extra(),
            **self.config.model.options,
        )

    def _model_extra(self) -> dict[str, Any]:
        return {}

    def forward(self, model: nn.Module, batch: dict[str, Tensor]) -> Tensor:
        return model(batch["points"])  # type: ignore[no-any-return]

    # -- loss, predictions, metrics ----------------------------------------
    @abstractmethod
    def target(self, batch: dict[str, Tensor]) -> Tensor: ...

    def loss(self, logits: Tensor, batch: dict[str, Tensor], weight: Tensor | None = None) -> Tensor:
        """Cross-entropy, over points for segmentation: logits (B, [N,] K) -> scalar."""
        target = self.target(batch)
        if logits.dim() == 3:
            logits = logits.reshape(-1, logits.shape[-1])
            target = target.reshape(-1)
        if self.ignore_label is not None and not bool((target != self.ignore_label).any()):
            # Nothing to learn from (a batch of unlabelled points): a zero that
            # still reaches every parameter, where the mean would be 0 / 0.
            return logits.float().sum() * 0.0
        return F.cross_entropy(
            logits.float(), target, weight=weight, label_smoothing=self.config.optim.label_smoothing,
            ignore_index=-100 if self.ignore_label is None else self.ignore_label,
        )  # fmt: skip

    def predict(self, logits: Tensor, batch: dict[str, Tensor]) -> Tensor:
        return logits.argmax(-1)

    @abstractmethod
    def new_metric(self, device: torch.device) -> Any: ...

    def update_metric(self, metric: Any, logits: Tensor, batch: dict[str, Tensor]) -> None:
        metric.update(self.predict(logits, batch), self.target(batch))

    @abstractmethod
    def summarize(self, metric: Any) -> dict[str, Any]:
        """Plain numbers: the main metric and the per-class table."""

    def table_values(self, metric: Any) -> dict[str, float]:
        """The columns of the paper's one-row table (``metrics.format_table``)."""
        return metric.table_values(self.class_names)  # type: ignore[no-any-return]

    def model_record(self) -> dict[str, Any]:
        """What a checkpoint records about the network's input and output, so that
        inference can check a scene against it."""
        return {
            "task": self.config.task,
            "name": self.config.model.name,
            "options": dict(self.config.model.options),
            "num_classes": len(self.class_names),
            "in_channels": self.in_channels,
            "class_names": self.class_names,
            "num_points": self.config.data.num_points,
            **self._model_extra(),
        }


def json_number(value: float) -> float | None:
    """A float for JSON: None where the metric is undefined (NaN)."""
    value = float(value)
    return None if math.isnan(value) else value


def _confusion_summary(metric: ConfusionMatrix, names: list[str]) -> dict[str, Any]:
    iou = metric.iou
    return {
        "miou": json_number(metric.miou),
        "overall_accuracy": json_number(metric.overall_accuracy),
        "mean_class_accuracy": json_number(metric.mean_class_accuracy),
        "per_class_iou": {name: json_number(v) for name, v in zip(names, iou)},
        # The counts themselves, so folds and runs can be pooled later.
        "confusion": metric.matrix.cpu().tolist(),
    }


class Classification(Task):
    """ModelNet40: one label per cloud; overall and mean class accuracy."""

    main_metric = "overall_accuracy"

    def __init__(self, config: TrainConfig, data_dir: Path) -> None:
        super().__init__(config, data_dir)
        from contextnet3d.modelnet40 import ModelNet40

        self._dataset_class = ModelNet40
        self._names: list[str] | None = None

    def dataset(self, split: str) -> Dataset[dict[str, Any]]:
        d = self.config.data
        dataset = self._dataset_class(
            self.data_dir, "train" if split == "train" else "test", num_points=d.num_points, normals=d.normals
        )
        self._names = list(dataset.shape_names)
        return dataset  # type: ignore[no-any-return]

    @property
    def class_names(self) -> list[str]:
        if self._names is None:
            self.dataset("val")
        assert self._names is not None
        return self._names

    @property
    def in_channels(self) -> int:
        return 6 if self.config.data.normals else 3

    def target(self, batch: dict[str, Tensor]) -> Tensor:
        return batch["label"].reshape(-1)

    def new_metric(self, device: torch.device) -> ConfusionMatrix:
        return ConfusionMatrix(len(self.class_names), device=device)

    def table_values(self, metric: ConfusionMatrix) -> dict[str, float]:
        # ModelNet40 tables report accuracy, overall and per class, not IoU.
        per_class = dict(zip(self.class_names, (float(v) for v in metric.class_accuracy)))
        return {"OA": metric.overall_accuracy, "mAcc": metric.mean_class_accuracy, **per_class}

    def summarize(self, metric: ConfusionMatrix) -> dict[str, Any]:
        out = _confusion_summary(metric, self.class_names)
        out.pop("per_class_iou")
        out["per_class_accuracy"] = {n: json_number(v) for n, v in zip(self.class_names, metric.class_accuracy)}
        return out


class PartSegmentation(Task):
    """ShapeNet part: a part per point, the category fed one-hot; the prediction is
    the argmax over the category's own parts; instance and class mIoU."""

    main_metric = "instance_miou"

    def __init__(self, config: TrainConfig, data_dir: Path) -> None:
        super().__init__(config, data_dir)
        from contextnet3d.shapenet_part import ShapeNetPart

        self._dataset_class = ShapeNetPart
        self._info: Any = None
        self._masks: dict[torch.device, Tensor] = {}

    def dataset(self, split: str) -> Dataset[dict[str, Any]]:
        d = self.config.data
        name = d.train_split if split == "train" else d.val_split
        dataset = self._dataset_class(self.data_dir, name, normals=d.normals)
        self._info = dataset
        return dataset  # type: ignore[no-any-return]

    def _meta(self) -> Any:
        if self._info is None:
            self.dataset("val")
        return self._info

    @property
    def class_names(self) -> list[str]:
        return [f"part_{k}" for k in range(self._meta().num_classes)]

    @property
    def category_names(self) -> list[str]:
        return list(self._meta().categories)

    @property
    def parts_of_category(self) -> list[list[int]]:
        return [list(parts) for parts in self._meta().parts_of_category]

    @property
    def in_channels(self) -> int:
        return 6 if self.config.data.normals else 3

    def _model_extra(self) -> dict[str, Any]:
        return {"num_categories": len(self.category_names)}

    def forward(self, model: nn.Module, batch: dict[str, Tensor]) -> Tensor:
        return model(batch["points"], batch["category"].reshape(-1))  # type: ignore[no-any-return]

    def target(self, batch: dict[str, Tensor]) -> Tensor:
        return batch["labels"]

    def _mask(self, device: torch.device) -> Tensor:
        """(categories, parts): True where the part belongs to the category."""
        if device not in self._masks:
            mask = torch.zeros(len(self.category_names), len(self.class_names), dtype=torch.bool)
            for c, parts in enumerate(self.parts_of_category):
                mask[c, parts] = True
            self._masks[device] = mask.to(device)
        return self._masks[device]

    def predict(self, logits: Tensor, batch: dict[str, Tensor]) -> Tensor:
        allowed = self._mask(logits.device)[batch["category"].reshape(-1)]  # (B, K)
        return logits.masked_fill(~allowed[:, None, :], float("-inf")).argmax(-1)

    def new_metric(self, device: torch.device) -> PartSegmentationIoU:
        return PartSegmentationIoU(self.parts_of_category, self.category_names)

    def update_metric(self, metric: Any, logits: Tensor, batch: dict[str, Tensor]) -> None:
        metric.update(self.predict(logits, batch), batch["labels"], batch["category"].reshape(-1))

    def table_values(self, metric: PartSegmentationIoU) -> dict[str, float]:
        return metric.table_values()

    def summarize(self, metric: PartSegmentationIoU) -> dict[str, Any]:
        return {
            "instance_miou": float(metric.instance_miou),
            "class_miou": float(metric.class_miou),
            "per_category_miou": {k: json_number(v) for k, v in metric.per_category.items()},
        }


class SemanticSegmentation(Task):
    """S3DIS, or prepared scenes with their ``data.classes``: a class per point of
    each block; mIoU, overall and mean class accuracy from the confusion matrix
    pooled over every scored point (PointNet's protocol: the sampled points of the
    test area's blocks; points without a label are left out)."""

    main_metric = "miou"
    ignore_label = NO_LABEL

    def dataset(self, split: str) -> Dataset[dict[str, Any]]:
        from contextnet3d.s3dis.dataset import S3DISBlocks, S3DISRandomBlocks, fold_areas, split_areas

        d = self.config.data
        if d.test_areas is None:
            areas: list[int] | list[str] = fold_areas(d.test_area, "train" if split == "train" else "test")
        else:
            train, test = split_areas(self.data_dir, d.test_areas)
            areas = train if split == "train" else test
        if split == "train" and d.blocks == "random":
            if d.test_areas is not None or d.classes is not None:
                raise ConfigError(
                    "data.blocks=random draws from collected S3DIS rooms (data.test_area, S3DIS's classes); "
                    "for prepared scenes use data.blocks=grid"
                )
            return S3DISRandomBlocks(
                self.data_dir / d.rooms, areas, channels=d.channels, num_point=d.num_points,  # type: ignore[arg-type]
                coverage=d.random_coverage, seed=self.config.run.seed,
            )  # fmt: skip
        return S3DISBlocks(self.data_dir, areas, channels=d.channels, num_classes=len(self.class_names))

    @property
    def class_names(self) -> list[str]:
        from contextnet3d.s3dis import CLASSES

        classes = self.config.data.classes
        return list(CLASSES) if classes is None else list(classes)

    @property
    def in_channels(self) -> int:
        return S3DIS_CHANNELS[self.config.data.channels]

    def target(self, batch: dict[str, Tensor]) -> Tensor:
        return batch["labels"]

    def new_metric(self, device: torch.device) -> ConfusionMatrix:
        # Points without a label (255) are not scored.
        return ConfusionMatrix(len(self.class_names), device=device, ignore_index=NO_LABEL)

    def summarize(self, metric: ConfusionMatrix) -> dict[str, Any]:
        return _confusion_summary(metric, self.class_names)

    @functools.cached_property
    def block_frame(self) -> dict[str, Any]:
        """How the training blocks were cut and centred (``block_size``, and
        ``features``: ``pointnet`` or ``centered``), which inference must repeat:
        the prepared folder's recorded parameters for grid blocks, the random
        sampler's for random blocks."""
        from contextnet3d.blocks import BlockOptions
        from contextnet3d.s3dis.prepare import prepared_block_options

        options = BlockOptions() if self.config.data.blocks == "random" else prepared_block_options(self.data_dir)
        return {"features": options.features, "block_size": options.block_size}

    def model_record(self) -> dict[str, Any]:
        return {**super().model_record(), "channels": self.config.data.channels, **self.block_frame}


TASK_CLASSES: dict[str, type[Task]] = {
    "cls": Classification,
    "partseg": PartSegmentation,
    "semseg": SemanticSegmentation,
}


def make_task(config: TrainConfig, data_dir: Path) -> Task:
    return TASK_CLASSES[config.task](config, data_dir)
