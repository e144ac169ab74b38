"""Evaluation metrics of the paper's three tasks, with the reference conventions.

- :class:`ConfusionMatrix` (semantic segmentation and classification): counts
  pooled over every point (or shape) seen, as PointNet's S3DIS evaluation does,
  then overall accuracy ``ΣTP / Σ``, mean class accuracy, per-class
  ``IoU = TP / (TP + FP + FN)`` and mIoU. ModelNet40's "accuracy" and "mean class
  accuracy" are this matrix's overall and mean class accuracy over shapes.
- :class:`PartSegmentationIoU` (ShapeNet part): per shape, the mean over its
  category's parts of the part IoU, a part absent from both prediction and
  ground truth scoring 1; instance mIoU averages shapes, class mIoU averages the
  category means.
- :func:`format_table` prints a result as one row of the paper's tables and
  :func:`write_results` stores it as JSON and CSV.

Both accumulators keep their counts as torch tensors on a chosen device and
offer ``reduce_`` to sum them over the processes of a ``torch.distributed`` run.

Metric values are fractions in [0, 1]; :func:`format_table` shows them as the
paper does (percent, one decimal). A value that is undefined on the data seen
(the IoU of a class absent from both ground truth and prediction, say) is NaN
in the accumulators and ``None`` in :meth:`ConfusionMatrix.as_dict` /
:func:`write_results`, so the JSON stays standard JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Union

import numpy as np
import numpy.typing as npt
import polars as pl
import torch
import torch.distributed as dist

from contextnet3d.io import write_atomically

__all__ = [
    "ConfusionMatrix",
    "PartSegmentationIoU",
    "format_table",
    "write_results",
]

#: Integer labels as a torch tensor, a numpy array or anything ``np.asarray`` takes.
Labels = Union[torch.Tensor, npt.ArrayLike]


def _as_label_tensor(labels: Labels, name: str, device: torch.device) -> torch.Tensor:
    """``labels`` as an int64 tensor on ``device``; a clear error for non-integers."""
    if isinstance(labels, torch.Tensor):
        tensor = labels
    else:
        array = np.asarray(labels)
        if array.size == 0:
            array = array.astype(np.int64)  # np.asarray([]) is float64: nothing to count either way
        if not (np.issubdtype(array.dtype, np.integer) and array.dtype != np.bool_):
            raise TypeError(
                f"{name} must hold integer labels, got a numpy array of dtype {array.dtype}"
                " (pass predicted labels, e.g. logits.argmax(-1), not scores)"
            )
        # torch.from_numpy warns on read-only arrays (memory-mapped labels are) and
        # refuses negative strides (a reversed view): a copy is needed anyway
        # unless the array is already a writable int64 one.
        if not array.flags.writeable or array.dtype != np.int64 or any(stride < 0 for stride in array.strides):
            array = array.astype(np.int64)
        tensor = torch.from_numpy(array)
    if tensor.dtype.is_floating_point or tensor.dtype.is_complex or tensor.dtype == torch.bool:
        raise TypeError(
            f"{name} must hold integer labels, got a tensor of dtype {tensor.dtype}"
            " (pass predicted labels, e.g. logits.argmax(-1), not scores)"
        )
    return tensor.to(device=device, dtype=torch.int64)


def _check_range(labels: torch.Tensor, name: str, upper: int, what: str, keep: torch.Tensor | None = None) -> None:
    """Raise ``ValueError`` naming the first label outside ``[0, upper)`` (among ``keep``)."""
    if labels.numel() == 0:
        return
    # One min/max pass (a sync point): cheaper than building a mask of bad labels,
    # which is only built once a bad label is known to exist.
    checked = labels if keep is None else torch.where(keep, labels, 0)
    low, high = torch.aminmax(checked)
    if int(low) >= 0 and int(high) < upper:
        return
    first = int(checked[(checked < 0) | (checked >= upper)][0])
    raise ValueError(
        f"{name} holds the label {first}, outside [0, {upper}) ({upper} {what});"
        " check the label mapping, or pass ignore_index for a padding value"
    )


def _distributed_sum_(tensors: Sequence[torch.Tensor], group: Any) -> None:
    """All-reduce (SUM) each tensor in place when ``torch.distributed`` is running."""
    if not (dist.is_available() and dist.is_initialized()):
        return
    for tensor in tensors:
        dist.all_reduce(tensor, op=dist.ReduceOp.SUM, group=group)


def _nan_to_none(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


class ConfusionMatrix:
    """Confusion counts pooled over every label seen, and the metrics derived from them.

    Rows are ground truth, columns prediction: ``matrix[t, p]`` counts the points
    (or shapes) of class ``t`` predicted as ``p``. Counts are pooled, not averaged
    per batch, so the result does not depend on how the data was batched
    (PointNet's S3DIS protocol; the paper's 6-fold table pools the folds, see
    :meth:`merge`).

    A class absent from both ground truth and prediction has no defined IoU: it
    is NaN in :attr:`iou` and left out of :attr:`miou`. Counting it as 0 would
    punish a model for correctly never predicting it, and PointNet's script
    divides by zero there; on the pooled 13-class S3DIS table every class is
    present, so the convention only matters for partial evaluations (one area,
    a few rooms). Likewise a class without ground truth is NaN in
    :attr:`class_accuracy` and left out of :attr:`mean_class_accuracy`.

    Args:
        num_classes: number of classes ``C``; labels are ``0 .. C-1``.
        device: where the (C, C) int64 counts live (the default: CPU). Put them on
            the model's GPU for a NCCL :meth:`reduce_` and to avoid copying
            predictions to the host.
        ignore_index: a ground-truth label whose points are not counted (padding,
            unlabelled points); it may lie outside ``0 .. C-1`` (e.g. -1 or 255).
    """

    def __init__(
        self,
        num_classes: int,
        *,
        device: torch.device | str | None = None,
        ignore_index: int | None = None,
    ) -> None:
        if isinstance(num_classes, bool) or not isinstance(num_classes, int) or num_classes < 1:
            raise ValueError(f"num_classes must be a positive integer, got {num_classes!r}")
        self.num_classes = num_classes
        self.ignore_index = ignore_index
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.matrix = torch.zeros((num_classes, num_classes), dtype=torch.int64, device=self.device)
        self.reduced = False

    @classmethod
    def from_matrix(
        cls,
        matrix: torch.Tensor | npt.ArrayLike,
        *,
        device: torch.device | str | None = None,
    ) -> ConfusionMatrix:
        """A confusion matrix holding given counts (e.g. one read back from :meth:`as_dict`).

        Args:
            matrix: (C, C) non-negative integer counts, rows ground truth.
            device: where the counts live (default CPU).
        """
        counts = _as_label_tensor(matrix, "matrix", torch.device("cpu"))
        if counts.ndim != 2 or counts.shape[0] != counts.shape[1] or counts.shape[0] == 0:
            raise ValueError(f"matrix must be a square (C, C) array with C >= 1, got shape {tuple(counts.shape)}")
        if bool((counts < 0).any()):
            raise ValueError("matrix holds negative counts")
        result = cls(int(counts.shape[0]), device=device)
        result.matrix.copy_(counts)
        return result

    def update(self, pred: Labels, target: Labels) -> None:
        """Add the counts of one batch.

        Args:
            pred: predicted labels, any shape (flattened); torch or numpy integers.
            target: ground-truth labels of the same shape.

        Raises:
            ValueError: shapes differ, or a label (outside ``ignore_index``) is not
                in ``0 .. C-1``.
            TypeError: floating-point or boolean input (scores instead of labels).
            RuntimeError: the matrix was already reduced across processes.
        """
        if self.reduced:
            raise RuntimeError(
                "this ConfusionMatrix was already reduced across processes; adding to it"
                " would mix global and local counts (reset() it, or use a new one)"
            )
        pred_t = _as_label_tensor(pred, "pred", self.device)
        target_t = _as_label_tensor(target, "target", self.device)
        if pred_t.shape != target_t.shape:
            raise ValueError(
                f"pred has shape {tuple(pred_t.shape)} but target has shape {tuple(target_t.shape)};"
                " they must match (pass predicted labels, e.g. logits.argmax(-1), not scores)"
            )
        pred_t = pred_t.reshape(-1)
        target_t = target_t.reshape(-1)
        keep = None if self.ignore_index is None else target_t != self.ignore_index
        _check_range(target_t, "target", self.num_classes, "classes", keep)
        _check_range(pred_t, "pred", self.num_classes, "classes", keep)
        # One bincount over the flattened (row, column) index: no loop over points.
        # Ignored points go to one spare bin past the matrix instead of being
        # masked out (boolean indexing costs more than the count itself). Without
        # weights, bincount is deterministic on CUDA too.
        cells_in_matrix = self.num_classes * self.num_classes
        cells = target_t * self.num_classes + pred_t
        if keep is not None:
            cells = torch.where(keep, cells, cells_in_matrix)
        counts = torch.bincount(cells, minlength=cells_in_matrix + 1)[:cells_in_matrix]
        self.matrix += counts.reshape(self.num_classes, self.num_classes)

    def reset(self) -> None:
        """Zero the counts (e.g. at the start of an epoch's evaluation)."""
        self.matrix.zero_()
        self.reduced = False

    def reduce_(self, group: Any = None) -> ConfusionMatrix:
        """Sum the counts over all processes, in place; call once, after every update.

        A no-op without an initialised ``torch.distributed`` process group. With
        NCCL the matrix must live on this rank's GPU (``device=``).

        Args:
            group: the process group (default: the whole world).

        Returns:
            ``self``, for chaining (``matrix.reduce_().miou``).

        Raises:
            RuntimeError: called a second time (it would count the other ranks twice).
        """
        if self.reduced:
            raise RuntimeError("reduce_() was already called on this ConfusionMatrix; a second call double-counts")
        _distributed_sum_([self.matrix], group)
        self.reduced = True
        return self

    def merge(self, other: ConfusionMatrix) -> ConfusionMatrix:
        """A new matrix holding the counts of both (pooling folds or evaluation shards).

        Args:
            other: a matrix with the same number of classes.
        """
        if not isinstance(other, ConfusionMatrix):
            raise TypeError(f"can only merge a ConfusionMatrix, got {type(other).__name__}")
        if other.num_classes != self.num_classes:
            raise ValueError(f"cannot merge a {other.num_classes}-class matrix into a {self.num_classes}-class one")
        merged = ConfusionMatrix(self.num_classes, device=self.device, ignore_index=self.ignore_index)
        merged.matrix = self.matrix + other.matrix.to(self.device)
        # Reduced counts are global: reducing (or adding local counts to) the sum again would be wrong.
        merged.reduced = self.reduced or other.reduced
        return merged

    def __add__(self, other: ConfusionMatrix) -> ConfusionMatrix:
        return self.merge(other)

    # Metrics. Computed in float64 on the host: C is small, and exact counts
    # beyond 2**24 would lose precision in float32.

    def _counts(self) -> npt.NDArray[np.float64]:
        return self.matrix.detach().cpu().numpy().astype(np.float64)

    @property
    def total(self) -> int:
        """Number of labels counted."""
        return int(self.matrix.sum())

    @property
    def true_positives(self) -> npt.NDArray[np.int64]:
        """(C,) correctly predicted labels per class (the diagonal)."""
        return self.matrix.diagonal().cpu().numpy().astype(np.int64)

    @property
    def overall_accuracy(self) -> float:
        """ΣTP / Σ over all labels counted; NaN when nothing was counted."""
        counts = self._counts()
        total = counts.sum()
        return float(np.trace(counts) / total) if total > 0 else math.nan

    @property
    def class_accuracy(self) -> npt.NDArray[np.float64]:
        """(C,) TP / ground-truth count per class (recall); NaN for a class without ground truth."""
        counts = self._counts()
        ground_truth = counts.sum(axis=1)
        return self._ratio(np.diag(counts), ground_truth)

    @property
    def mean_class_accuracy(self) -> float:
        """Mean of :attr:`class_accuracy` over the classes that have ground truth."""
        return self._defined_mean(self.class_accuracy)

    @property
    def iou(self) -> npt.NDArray[np.float64]:
        """(C,) TP / (TP + FP + FN) per class; NaN for a class absent from both ground truth and prediction."""
        counts = self._counts()
        true_positive = np.diag(counts)
        union = counts.sum(axis=1) + counts.sum(axis=0) - true_positive
        return self._ratio(true_positive, union)

    @property
    def miou(self) -> float:
        """Mean of :attr:`iou` over the classes that occur in ground truth or prediction."""
        return self._defined_mean(self.iou)

    @property
    def classes_in_miou(self) -> int:
        """How many classes :attr:`miou` averages (those with TP + FP + FN > 0)."""
        return int(np.count_nonzero(~np.isnan(self.iou)))

    @staticmethod
    def _ratio(numerator: npt.NDArray[np.float64], denominator: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        result = np.full(numerator.shape, np.nan)
        defined = denominator > 0
        result[defined] = numerator[defined] / denominator[defined]
        return result

    @staticmethod
    def _defined_mean(values: npt.NDArray[np.float64]) -> float:
        defined = values[~np.isnan(values)]
        # np.nanmean warns on an all-NaN input; an empty matrix has no mean.
        return float(defined.mean()) if defined.size else math.nan

    def _class_names(self, class_names: Sequence[str] | None) -> list[str]:
        if class_names is None:
            return [str(index) for index in range(self.num_classes)]
        names = [str(name) for name in class_names]
        if len(names) != self.num_classes:
            raise ValueError(f"got {len(names)} class names for a {self.num_classes}-class matrix")
        if len(set(names)) != len(names):
            raise ValueError(f"class names repeat: {names}")
        return names

    def table_values(self, class_names: Sequence[str] | None = None) -> dict[str, float]:
        """``{"mIoU", "OA", "mAcc", <class>: IoU, ...}`` for :func:`format_table`.

        Args:
            class_names: one name per class (default: the class indices).
        """
        names = self._class_names(class_names)
        values = {"mIoU": self.miou, "OA": self.overall_accuracy, "mAcc": self.mean_class_accuracy}
        values.update(zip(names, (float(value) for value in self.iou)))
        return values

    def as_dict(self, class_names: Sequence[str] | None = None) -> dict[str, Any]:
        """Every metric as plain JSON-able values (NaN written as ``None``).

        Keys: ``overall_accuracy``, ``mean_class_accuracy``, ``miou``,
        ``classes_in_miou``, ``iou`` and ``class_accuracy`` (``{class name: value}``),
        ``total`` and ``confusion_matrix`` (list of rows, ground truth by prediction;
        :meth:`from_matrix` reads it back).

        Args:
            class_names: one name per class (default: the class indices).
        """
        names = self._class_names(class_names)
        return {
            "overall_accuracy": _nan_to_none(self.overall_accuracy),
            "mean_class_accuracy": _nan_to_none(self.mean_class_accuracy),
            "miou": _nan_to_none(self.miou),
            "classes_in_miou": self.classes_in_miou,
            "iou": {name: _nan_to_none(value) for name, value in zip(names, self.iou)},
            "class_accuracy": {name: _nan_to_none(value) for name, value in zip(names, self.class_accuracy)},
            "total": self.total,
            "confusion_matrix": self.matrix.cpu().tolist(),
        }

    def __repr__(self) -> str:
        return f"ConfusionMatrix(num_classes={self.num_classes}, total={self.total}, device={self.device})"


class PartSegmentationIoU:
    """ShapeNet-part IoU: per-shape part mIoU, averaged per shape and per category.

    For each shape, the IoU of each part of the shape's category is
    ``|pred == p and target == p| / |pred == p or target == p|``, with a part
    absent from both prediction and ground truth scoring 1; the shape's IoU is
    the mean over its category's parts. Points predicted as a part of another
    category count as misses of their true part. :attr:`instance_miou` averages
    shapes, :attr:`class_miou` averages the category means over the categories
    that have shapes.

    Args:
        parts_of_category: for each category, its global part ids (ShapeNet part:
            16 categories, 50 parts).
        category_names: one name per category.
        device: where the per-category sums live (default CPU).
        ignore_index: a ground-truth label for padding points (shapes of different
            sizes in one batch); those points are not counted.
    """

    def __init__(
        self,
        parts_of_category: Sequence[Sequence[int]],
        category_names: Sequence[str],
        *,
        device: torch.device | str | None = None,
        ignore_index: int | None = None,
    ) -> None:
        parts = [[int(part) for part in category_parts] for category_parts in parts_of_category]
        names = [str(name) for name in category_names]
        if len(parts) != len(names):
            raise ValueError(f"got {len(names)} category names for {len(parts)} categories of parts")
        if not parts:
            raise ValueError("parts_of_category is empty")
        for name, category_parts in zip(names, parts):
            if not category_parts:
                raise ValueError(f"category {name!r} has no parts")
            if min(category_parts) < 0:
                raise ValueError(f"category {name!r} has a negative part id: {category_parts}")
            if len(set(category_parts)) != len(category_parts):
                raise ValueError(f"category {name!r} lists a part twice: {category_parts}")
        if len(set(names)) != len(names):
            raise ValueError(f"category names repeat: {names}")
        self.parts_of_category = parts
        self.category_names = names
        self.ignore_index = ignore_index
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.num_parts = max(max(category_parts) for category_parts in parts) + 1
        membership = torch.zeros((len(parts), self.num_parts), dtype=torch.bool)
        for category, category_parts in enumerate(parts):
            membership[category, category_parts] = True
        #: (K, P) whether part p belongs to category k.
        self._membership = membership.to(self.device)
        self.iou_sum = torch.zeros(len(parts), dtype=torch.float64, device=self.device)
        self.shape_count = torch.zeros(len(parts), dtype=torch.int64, device=self.device)
        self.reduced = False

    @property
    def num_categories(self) -> int:
        """Number of categories."""
        return len(self.parts_of_category)

    def shape_iou(self, pred: Labels, target: Labels, category: Labels) -> torch.Tensor:
        """The IoU of each shape of a batch, without accumulating it.

        Args:
            pred: (B, N) predicted global part ids.
            target: (B, N) ground-truth global part ids.
            category: (B,) category index of each shape.

        Returns:
            (B,) float64 tensor on :attr:`device`.

        Raises:
            ValueError: shapes that do not fit, a label outside the part ids, or a
                ground-truth part that is not one of its shape's category's parts.
        """
        pred_t = _as_label_tensor(pred, "pred", self.device)
        target_t = _as_label_tensor(target, "target", self.device)
        category_t = _as_label_tensor(category, "category", self.device)
        if pred_t.ndim != 2 or pred_t.shape != target_t.shape:
            raise ValueError(
                f"pred and target must both have shape (B, N), got {tuple(pred_t.shape)} and"
                f" {tuple(target_t.shape)} (pass predicted part ids, e.g. logits.argmax(-1), not scores)"
            )
        batch, _ = pred_t.shape
        if category_t.shape != (batch,):
            raise ValueError(f"category must have shape ({batch},) for a batch of {batch} shapes, got {tuple(category_t.shape)}")
        _check_range(category_t, "category", self.num_categories, "categories")
        keep = None if self.ignore_index is None else target_t != self.ignore_index
        _check_range(target_t, "target", self.num_parts, "parts", keep)
        _check_range(pred_t, "pred", self.num_parts, "parts", keep)
        if keep is not None:
            # Any valid part id: these points go to the spare bin below.
            target_t = torch.where(keep, target_t, 0)
            pred_t = torch.where(keep, pred_t, 0)
        parts_of_shape = self._membership[category_t]  # (B, P)
        target_in_category = parts_of_shape.gather(1, target_t)  # (B, N)
        if keep is not None:
            target_in_category |= ~keep
        if not bool(target_in_category.all()):
            bad_shape, bad_point = (int(index) for index in torch.nonzero(~target_in_category)[0])
            bad_category = int(category_t[bad_shape])
            raise ValueError(
                f"shape {bad_shape} of the batch is a {self.category_names[bad_category]!r} but its ground truth"
                f" holds part {int(target_t[bad_shape, bad_point])}, which is not one of that category's parts"
                f" {self.parts_of_category[bad_category]}; check the category labels against the part labels"
            )

        # (shape, part) cells counted with one bincount each for the whole batch;
        # points that do not count (ignored, or a miss for the intersection) go
        # to one spare bin past the B * P cells.
        cells_in_batch = batch * self.num_parts
        shape_offset = torch.arange(batch, device=self.device).unsqueeze(1) * self.num_parts

        def per_shape_counts(labels: torch.Tensor, counted: torch.Tensor | None) -> torch.Tensor:
            cells = shape_offset + labels
            if counted is not None:
                cells = torch.where(counted, cells, cells_in_batch)
            counts = torch.bincount(cells.reshape(-1), minlength=cells_in_batch + 1)[:cells_in_batch]
            return counts.reshape(batch, self.num_parts)

        hit = pred_t == target_t
        intersection = per_shape_counts(target_t, hit if keep is None else hit & keep)
        union = per_shape_counts(target_t, keep) + per_shape_counts(pred_t, keep) - intersection
        part_iou = torch.where(
            union > 0,
            intersection.double() / union.clamp(min=1).double(),
            torch.ones((), dtype=torch.float64, device=self.device),
        )
        in_category = parts_of_shape.double()
        return (part_iou * in_category).sum(dim=1) / in_category.sum(dim=1)

    def update(self, pred: Labels, target: Labels, category: Labels) -> None:
        """Add the shapes of one batch.

        Args:
            pred: (B, N) predicted global part ids (the argmax over the shape's
                category's parts, as the reference protocol predicts).
            target: (B, N) ground-truth global part ids.
            category: (B,) category index of each shape.

        Raises:
            ValueError: see :meth:`shape_iou`.
            RuntimeError: the sums were already reduced across processes.
        """
        if self.reduced:
            raise RuntimeError(
                "this PartSegmentationIoU was already reduced across processes; adding to it"
                " would mix global and local sums (reset() it, or use a new one)"
            )
        ious = self.shape_iou(pred, target, category)
        category_t = _as_label_tensor(category, "category", self.device)
        # A one-hot product rather than index_add_: float atomics on CUDA would make
        # the sums depend on thread timing, and runs are meant to be reproducible.
        one_hot = torch.nn.functional.one_hot(category_t, self.num_categories)
        self.iou_sum += (one_hot.double() * ious.unsqueeze(1)).sum(dim=0)
        self.shape_count += one_hot.sum(dim=0)

    def reset(self) -> None:
        """Zero the sums and counts."""
        self.iou_sum.zero_()
        self.shape_count.zero_()
        self.reduced = False

    def reduce_(self, group: Any = None) -> PartSegmentationIoU:
        """Sum the per-category IoU sums and shape counts over all processes, in place.

        A no-op without an initialised ``torch.distributed`` process group; call
        once, after every update.

        Args:
            group: the process group (default: the whole world).

        Returns:
            ``self``, for chaining.

        Raises:
            RuntimeError: called a second time (it would count the other ranks twice).
        """
        if self.reduced:
            raise RuntimeError("reduce_() was already called on this PartSegmentationIoU; a second call double-counts")
        _distributed_sum_([self.iou_sum, self.shape_count], group)
        self.reduced = True
        return self

    @property
    def shapes(self) -> dict[str, int]:
        """Number of shapes seen per category."""
        return dict(zip(self.category_names, (int(count) for count in self.shape_count.cpu())))

    @property
    def per_category(self) -> dict[str, float]:
        """Mean shape IoU per category; NaN for a category without shapes."""
        sums = self.iou_sum.cpu().numpy()
        counts = self.shape_count.cpu().numpy()
        return {
            name: float(total / count) if count > 0 else math.nan
            for name, total, count in zip(self.category_names, sums, counts)
        }

    @property
    def instance_miou(self) -> float:
        """Mean IoU over all shapes seen (the paper's "mean"); NaN before any shape."""
        count = int(self.shape_count.sum())
        return float(self.iou_sum.sum()) / count if count else math.nan

    @property
    def class_miou(self) -> float:
        """Mean of the per-category means over the categories that have shapes."""
        means = [value for value in self.per_category.values() if not math.isnan(value)]
        return sum(means) / len(means) if means else math.nan

    def table_values(self) -> dict[str, float]:
        """``{"instance mIoU", "class mIoU", <category>: IoU, ...}`` for :func:`format_table`."""
        return {"instance mIoU": self.instance_miou, "class mIoU": self.class_miou, **self.per_category}

    def as_dict(self) -> dict[str, Any]:
        """Every metric as plain JSON-able values (NaN written as ``None``).

        Keys: ``instance_miou``, ``class_miou``, ``per_category`` (``{name: IoU}``),
        ``shapes`` (``{name: count}``).
        """
        return {
            "instance_miou": _nan_to_none(self.instance_miou),
            "class_miou": _nan_to_none(self.class_miou),
            "per_category": {name: _nan_to_none(value) for name, value in self.per_category.items()},
            "shapes": self.shapes,
        }

    def __repr__(self) -> str:
        return (
            f"PartSegmentationIoU(categories={self.num_categories}, parts={self.num_parts},"
            f" shapes={int(self.shape_count.sum())}, device={self.device})"
        )


def format_table(
    row_name: str,
    values: Mapping[str, float | None],
    columns: Sequence[str],
    *,
    percent: bool = True,
    decimals: int = 1,
) -> str:
    """One result as a plain-text table in the paper's layout: a header and one row.

    Example (``columns = ["mIoU", "OA", "ceiling", ...]``)::

             | mIoU |   OA | ceiling | ...
        -----+------+------+---------+-...
        Ours | 55.6 | 84.9 |    92.6 | ...

    Args:
        row_name: the row's label (the method, or the run's name).
        values: metric name to value (fractions; ``None`` or NaN print as "-", as
            the paper prints a value not reported).
        columns: which values to print, in order (the summary metrics first, then
            one per class).
        percent: print ``100 * value`` as the paper does.
        decimals: digits after the point.

    Raises:
        KeyError: a column that ``values`` lacks (named, with the keys it has).
    """
    missing = [column for column in columns if column not in values]
    if missing:
        raise KeyError(f"format_table: no value for column(s) {missing}; the values have {list(values)}")

    def cell(value: float | None) -> str:
        if value is None or math.isnan(value):
            return "-"
        return f"{value * 100 if percent else value:.{decimals}f}"

    cells = [cell(values[column]) for column in columns]
    widths = [max(len(column), len(text)) for column, text in zip(columns, cells)]
    first_width = len(row_name)
    header = " | ".join([" " * first_width, *(column.rjust(width) for column, width in zip(columns, widths))])
    rule = "-+-".join(["-" * first_width, *("-" * width for width in widths)])
    row = " | ".join([row_name, *(text.rjust(width) for text, width in zip(cells, widths))])
    return "\n".join([header, rule, row])


def _plain(value: Any, key: str) -> Any:
    """``value`` as JSON-able Python values: NaN to None, numpy/torch scalars to numbers."""
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return None if math.isnan(value) else value
    if isinstance(value, Mapping):
        return {str(name): _plain(item, f"{key}/{name}") for name, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item, f"{key}[{index}]") for index, item in enumerate(value)]
    raise TypeError(f"write_results: {key or 'results'} is a {type(value).__name__}, which JSON cannot hold")


def _flatten(results: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Scalars of nested mappings as ``parent/child`` columns; lists are left to the JSON."""
    columns: dict[str, Any] = {}
    for name, value in results.items():
        column = f"{prefix}{name}"
        if isinstance(value, Mapping):
            columns.update(_flatten(value, f"{column}/"))
        elif not isinstance(value, list):
            columns[column] = value
    return columns


def write_results(path_stem: str | Path, results: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write ``<stem>.json`` (everything) and ``<stem>.csv`` (one row), each atomically.

    The CSV has a column per scalar: nested mappings become ``parent/child``
    columns (``iou/ceiling``); lists (the confusion matrix) are in the JSON only.
    NaN is written as JSON ``null`` and an empty CSV cell.

    Args:
        path_stem: the files' path without extension (``run/checkpoints/best``);
            its folder must exist.
        results: metric name to value (e.g. :meth:`ConfusionMatrix.as_dict` plus
            run details); numbers, strings, None, nested mappings and lists.

    Returns:
        The JSON and CSV paths.
    """
    stem = Path(path_stem)
    if not stem.parent.is_dir():
        raise FileNotFoundError(f"write_results: folder {stem.parent} does not exist; create it first")
    plain = _plain(results, "")
    if not isinstance(plain, dict):
        raise TypeError(f"write_results: results must be a mapping, got {type(results).__name__}")
    json_path = stem.with_name(f"{stem.name}.json")
    csv_path = stem.with_name(f"{stem.name}.csv")
    text = json.dumps(plain, indent=2, allow_nan=False) + "\n"
    write_atomically(json_path, lambda temporary: temporary.write_text(text, encoding="utf-8"))
    table = pl.DataFrame({column: [value] for column, value in _flatten(plain).items()})
    write_atomically(csv_path, lambda temporary: table.write_csv(temporary))
    return json_path, csv_path
