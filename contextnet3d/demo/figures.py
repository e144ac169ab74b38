"""The demo's pictures (matplotlib, headless): labelled rooms from above and from
the side, ground truth beside each model's prediction, a class legend, and the
training curves."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from contextnet3d.s3dis.room import CLASSES

#: One colour per class (the order of ``CLASSES``), distinct at a glance.
CLASS_COLOURS = np.array(
    [
        (0.85, 0.85, 0.55), (0.55, 0.42, 0.30), (0.62, 0.74, 0.86), (0.95, 0.55, 0.10),
        (0.55, 0.20, 0.60), (0.10, 0.80, 0.90), (0.85, 0.20, 0.20), (0.20, 0.60, 0.20),
        (0.10, 0.25, 0.85), (0.95, 0.45, 0.75), (0.45, 0.30, 0.10), (0.10, 0.10, 0.10),
        (0.60, 0.60, 0.60),
    ]
)  # fmt: skip


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _scatter(ax: Any, xyz: np.ndarray, labels: np.ndarray, view: str, max_points: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    pick = rng.permutation(len(xyz))[:max_points] if len(xyz) > max_points else np.arange(len(xyz))
    p, c = xyz[pick], CLASS_COLOURS[labels[pick]]
    if view == "top":
        # Drop the ceiling and beams' level so the room's contents show from above.
        order = np.argsort(p[:, 2])
        keep = order[p[order, 2] < np.quantile(xyz[:, 2], 0.97) - 0.35]
        ax.scatter(p[keep, 0], p[keep, 1], c=c[keep], s=0.4, linewidths=0, rasterized=True)
        ax.set_aspect("equal")
    else:
        # Side view along y: the points nearest the viewer drawn last.
        order = np.argsort(-p[:, 1])
        ax.scatter(p[order, 0], p[order, 2], c=c[order], s=0.4, linewidths=0, rasterized=True)
        ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def room_comparison(
    path: Path, xyz: np.ndarray, panels: Mapping[str, np.ndarray], *, title: str, max_points: int = 30_000
) -> Path:
    """One PNG: a column per panel (ground truth, then each model), rows top and side view.

    Args:
        path: the PNG to write.
        xyz: (N, 3) the room's points.
        panels: title -> (N,) labels (e.g. ``{"ground truth": ..., "3DContextNet": ...}``).
        title: the figure's title (the room).
        max_points: points drawn per panel (a random subset, the same in every panel).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(2, len(panels), figsize=(4.2 * len(panels), 7.0), squeeze=False)
    for col, (name, labels) in enumerate(panels.items()):
        _scatter(axes[0, col], xyz, labels, "top", max_points, seed=0)
        _scatter(axes[1, col], xyz, labels, "side", max_points, seed=0)
        axes[0, col].set_title(name)
    axes[0, 0].set_ylabel("top view (ceiling removed)")
    axes[1, 0].set_ylabel("side view")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=75)
    plt.close(fig)
    return path


def legend(path: Path) -> Path:
    """The class colours as a PNG legend."""
    plt = _pyplot()
    from matplotlib.patches import Patch

    fig = plt.figure(figsize=(8.0, 1.1))
    handles = [Patch(color=CLASS_COLOURS[i], label=name) for i, name in enumerate(CLASSES)]
    fig.legend(handles=handles, loc="center", ncol=7, frameon=False)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def training_curves(
    path: Path, curves: Mapping[str, Mapping[str, Sequence[Sequence[float]]]], *, against: str = "seconds"
) -> Path:  # fmt: skip
    """Training loss and held-out block mIoU, one line per model.

    Args:
        path: the PNG to write.
        curves: model name -> ``{"loss": [[seconds, step, value], ...], "miou": [...]}``.
        against: the x axis: ``seconds`` (wall time, the demo's budget) or ``steps``
            (the same on a busy machine as on an idle one).
    """
    plt = _pyplot()
    x = 0 if against == "seconds" else 1
    fig, (left, right) = plt.subplots(1, 2, figsize=(10.0, 3.6))
    for name, curve in curves.items():
        if curve["loss"]:
            left.plot([p[x] for p in curve["loss"]], [p[2] for p in curve["loss"]], label=name, linewidth=0.8)
        if curve["miou"]:
            right.plot([p[x] for p in curve["miou"]], [p[2] for p in curve["miou"]], marker="o", label=name)
    left.set_ylabel("training loss (class-weighted)")
    right.set_ylabel("held-out block mIoU")
    for ax in (left, right):
        ax.set_xlabel("seconds since the run started" if x == 0 else "training step")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
