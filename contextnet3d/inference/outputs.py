"""What ``contextnet3d predict`` writes for each input, every file atomically:

- ``<name>.ply``: the points in the input's own coordinates (float64 x, y, z),
  coloured by class (``--color-by prediction|truth|error``), with a ``label``
  property (the predicted class);
- ``<name>.las`` / ``<name>.laz`` (LAS/LAZ input only): the input with its
  classification set to the predicted class, every other attribute kept;
- ``<name>.labels.npy``: int64 (N,) predicted classes in the input's point order;
- ``<name>.summary.json``: per-class counts and, when the input's labels are
  ground truth in the network's classes (an S3DIS room's, or a scan's through
  ``--label-map``: ``contextnet3d.inference.truth``), OA / mIoU / mean class
  accuracy / per-class IoU over the points that have it.

``summary.json`` is written last: an input whose summary exists (for the same
checkpoint and options) is complete, and a rerun skips it.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from contextnet3d.io import write_atomically
from contextnet3d.metrics import ConfusionMatrix
from contextnet3d.train.tasks import json_number

ColorBy = Literal["prediction", "truth", "error"]

#: The usual S3DIS class colours (ceiling ... clutter), 0-255.
S3DIS_PALETTE = np.array(
    [
        [0, 255, 0], [0, 0, 255], [0, 255, 255], [255, 255, 0], [255, 0, 255], [100, 100, 255],
        [200, 200, 100], [170, 120, 200], [255, 0, 0], [200, 100, 100], [10, 200, 100],
        [200, 200, 200], [50, 50, 50],
    ],
    dtype=np.uint8,
)  # fmt: skip
#: ``error``: correct points grey, wrong ones red, points without truth black.
CORRECT, WRONG, UNKNOWN = (170, 170, 170), (230, 30, 30), (0, 0, 0)


def palette(num_classes: int) -> npt.NDArray[np.uint8]:
    """One colour per class: the S3DIS colours for 13 classes, else evenly spaced hues."""
    if num_classes == len(S3DIS_PALETTE):
        return S3DIS_PALETTE
    import colorsys

    hues = [colorsys.hsv_to_rgb(k / max(1, num_classes), 0.8, 0.95) for k in range(num_classes)]
    return (np.array(hues) * 255).round().astype(np.uint8)


def has_truth(truth: npt.NDArray[np.int64] | None) -> bool:
    """Whether any point has ground truth in the network's classes (truth is the
    class, or ``contextnet3d.inference.truth.UNSCORED``: see that module)."""
    return truth is not None and len(truth) > 0 and bool((truth >= 0).any())


def colours(
    predicted: npt.NDArray[np.int64], truth: npt.NDArray[np.int64] | None, num_classes: int, color_by: ColorBy
) -> npt.NDArray[np.uint8]:
    """Per-point colours (N, 3) for the PLY; points without truth are black in
    ``truth`` and ``error``.

    Raises:
        ValueError: ``truth`` or ``error`` asked for an input without usable labels.
    """
    table = palette(num_classes)
    if color_by == "prediction":
        return table[predicted]
    if truth is None:
        raise ValueError(f"--color-by {color_by} needs ground-truth labels in the network's {num_classes} classes")
    known = truth >= 0
    out = np.empty((len(predicted), 3), np.uint8)
    out[:] = UNKNOWN
    if color_by == "truth":
        out[known] = table[truth[known]]
    elif color_by == "error":
        out[known] = WRONG
        out[known & (predicted == truth)] = CORRECT
    else:
        raise ValueError(f"color_by must be prediction, truth or error, got {color_by!r}")
    return out


_VERTEX = np.dtype(
    [("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("label", "<i4")]
)


def write_ply(path: Path, xyz: npt.NDArray[np.float64], rgb: npt.NDArray[np.uint8], labels: npt.NDArray[np.int64]) -> None:
    """A binary little-endian PLY: double x, y, z, uchar red, green, blue, int label."""
    write_ply_chunks(path, len(xyz), iter([(xyz, rgb, labels)]))


def write_ply_chunks(
    path: Path,
    count: int,
    chunks: Iterator[tuple[npt.NDArray[np.float64], npt.NDArray[np.uint8], npt.NDArray[np.int64]]],
) -> None:
    """:func:`write_ply` from consecutive ``(xyz, rgb, labels)`` chunks holding
    ``count`` points in all (scans larger than memory)."""
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment written by contextnet3d predict\n"
        f"element vertex {count}\nproperty double x\nproperty double y\nproperty double z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty int label\nend_header\n"
    )

    def write(temporary: Path) -> None:
        written = 0
        with open(temporary, "wb") as f:
            f.write(header.encode("ascii"))
            for xyz, rgb, labels in chunks:
                vertex = np.empty(len(xyz), dtype=_VERTEX)
                vertex["x"], vertex["y"], vertex["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
                vertex["red"], vertex["green"], vertex["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
                vertex["label"] = labels
                vertex.tofile(f)
                written += len(vertex)
        if written != count:
            raise RuntimeError(f"{path}: {written} points written for a header of {count}; the input changed while labelled?")

    write_atomically(path, write)


def write_labels(path: Path, labels: npt.NDArray[np.int64]) -> None:
    def write(temporary: Path) -> None:
        with open(temporary, "wb") as f:
            np.save(f, np.asarray(labels, dtype=np.int64))

    write_atomically(path, write)


def summarize(
    predicted: npt.NDArray[np.int64],
    truth: npt.NDArray[np.int64] | None,
    class_names: list[str],
    *,
    truth_note: str | None = None,
) -> dict[str, Any]:
    """Per-class counts of the prediction and, with ground truth, its scores over
    the points that have it.

    Args:
        predicted: (N,) predicted classes.
        truth: (N,) the network's class of each point, ``-1`` where not scored;
            None without ground truth.
        class_names: the network's classes.
        truth_note: where the truth came from, or why the input's labels were
            not scored (recorded in the summary).
    """
    k = len(class_names)
    confusion = None
    if truth is not None:
        confusion = ConfusionMatrix(k)
        if has_truth(truth):
            known = truth >= 0
            confusion.update(predicted[known], truth[known])
    counts = np.bincount(predicted, minlength=k)[:k]
    return summary_from_counts(len(predicted), counts, confusion, class_names, truth_note=truth_note)


def summary_from_counts(
    points: int,
    predicted_counts: npt.NDArray[np.int64],
    confusion: ConfusionMatrix | None,
    class_names: list[str],
    *,
    truth_note: str | None = None,
) -> dict[str, Any]:
    """:func:`summarize` from counts already pooled (a tiled run's).

    Args:
        points: points labelled.
        predicted_counts: (classes,) points per predicted class.
        confusion: counts against the ground truth of the scored points, or None.
        class_names: the network's classes.
        truth_note: where the truth came from, or why there are no scores.
    """
    out: dict[str, Any] = {
        "points": int(points),
        "predicted_counts": {name: int(c) for name, c in zip(class_names, predicted_counts)},
    }
    scored = 0 if confusion is None else int(confusion.matrix.sum())
    if confusion is not None and scored > 0:
        out["scores"] = {
            "scored_points": scored,
            "truth": truth_note,
            "overall_accuracy": json_number(confusion.overall_accuracy),
            "miou": json_number(confusion.miou),
            "mean_class_accuracy": json_number(confusion.mean_class_accuracy),
            "per_class_iou": {name: json_number(v) for name, v in zip(class_names, confusion.iou)},
            "confusion": confusion.matrix.tolist(),
        }
    elif truth_note is not None:
        out["scores"] = None
        out["scores_skipped"] = truth_note if confusion is None else f"no point's label maps to a class ({truth_note})"
    return out


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    write_atomically(path, lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"))


def read_summary(path: Path) -> dict[str, Any] | None:
    """A finished input's summary, or None (absent or unreadable: redo it)."""
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None
