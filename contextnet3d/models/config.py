"""One configuration dataclass for every 3DContextNet variant, and the named presets."""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any, Literal

from contextnet3d.layers.inputs import check_count, is_pow2
from contextnet3d.layers.recalibration import GateKind

Task = Literal["cls", "semseg", "partseg"]

ROOT = 0
"""Node size meaning "the whole cloud" (the k-d root) in ``aggregation_node_sizes``."""


@dataclass(frozen=True)
class ContextNetConfig:
    """Everything that defines a 3DContextNet; defaults are the paper's classification net.

    Args:
        task: ``"cls"`` (B, N, C) -> (B, classes); ``"semseg"`` -> (B, N, classes);
            ``"partseg"`` (points, category) -> (B, N, classes).
        num_classes: output classes (40 ModelNet40, 13 S3DIS, 50 ShapeNet parts).
        in_channels: channels per input point (3 xyz, 6 with normals, 9 for S3DIS).
        num_categories: object categories fed one-hot to part segmentation.
        receptive_fields: points per region at each feature-learning level (paper:
            32-64-128 classification, 32-128-512 segmentation); powers of two,
            increasing, so every region is a k-d node.
        level_widths: the dense MLP of each level (paper: (64, 64, 128, 128),
            (64, 64, 256, 256), (64, 64, 512, 512)).
        theta_widths: MLP of the embedding theta = phi per level (paper: 64-128-256).
        value_widths: MLP of H per level (paper: 128-256-512).
        aggregation_widths: MLP widths of the aggregation stage, one layer per level;
            classification (1024, 512, 256); segmentation the hourglass
            (1024, 512, 256, 256, 512, 1024), encoder then decoder.
        aggregation_node_sizes: node size (points) each encoder level pools into;
            ``0`` is the root. None derives them (see ``resolved_node_sizes``).
        fc_widths: the fully connected layers before the head (paper: 256, 256).
        dropout: after each fully connected layer (paper: 0.5).
        local_cues: eq. 2 recalibration on (ablation switch).
        global_cues: eq. 3-4 non-local response on (ablation switch).
        progressive: aggregate along the tree; False aggregates once over all points
            (ablation switch).
        gate: form of the eq. 2 gating function: ``"se"``, ``"linear"``, ``"identity"``.
        gate_reduction: SE bottleneck ratio for ``gate="se"``.
        attention_scale: divide non-local logits by sqrt(d) (not in the paper).
        pass_region_representation: pass g(Y) of every level on to the next, as the
            ablation baseline does ("max-pooling ... local region representations
            which are concatenated with the corresponding point features").
    """

    task: Task = "cls"
    num_classes: int = 40
    in_channels: int = 3
    num_categories: int = 16
    receptive_fields: tuple[int, ...] = (32, 64, 128)
    level_widths: tuple[tuple[int, ...], ...] = (
        (64, 64, 128, 128),
        (64, 64, 256, 256),
        (64, 64, 512, 512),
    )
    theta_widths: tuple[tuple[int, ...], ...] = ((64,), (128,), (256,))
    value_widths: tuple[tuple[int, ...], ...] = ((128,), (256,), (512,))
    aggregation_widths: tuple[int, ...] = (1024, 512, 256)
    aggregation_node_sizes: tuple[int, ...] | None = None
    fc_widths: tuple[int, ...] = (256, 256)
    dropout: float = 0.5
    local_cues: bool = True
    global_cues: bool = True
    progressive: bool = True
    gate: GateKind = "se"
    gate_reduction: int = 16
    attention_scale: bool = False
    pass_region_representation: bool = True

    def __post_init__(self) -> None:
        if self.task not in ("cls", "semseg", "partseg"):
            raise ValueError(f"task must be 'cls', 'semseg' or 'partseg', got {self.task!r}")
        for name in ("num_classes", "in_channels"):
            check_count(getattr(self, name), name)
        if self.task == "partseg":
            check_count(self.num_categories, "num_categories")
        rf = self.receptive_fields
        n_levels = len(rf)
        if n_levels < 1 or not all(is_pow2(r) and r >= 2 for r in rf):
            raise ValueError(f"receptive_fields must be powers of two >= 2, got {rf}")
        if any(b <= a for a, b in zip(rf, rf[1:])):
            raise ValueError(f"receptive_fields must increase (nested k-d nodes), got {rf}")
        for name in ("level_widths", "theta_widths", "value_widths"):
            v = getattr(self, name)
            if len(v) != n_levels or any(len(w) == 0 or min(w) < 1 for w in v):
                raise ValueError(
                    f"{name} needs one non-empty tuple of positive widths per level "
                    f"({n_levels} levels), got {v}"
                )
        aw = self.aggregation_widths
        if self.is_segmentation and (len(aw) < 2 or len(aw) % 2):
            raise ValueError(f"segmentation aggregation_widths must be encoder + decoder, got {aw}")
        if not aw or min(aw) < 1:
            raise ValueError(f"aggregation_widths must be positive, got {aw}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        sizes = self.resolved_node_sizes()
        finite = [s for s in sizes if s != ROOT]
        if not all(is_pow2(s) for s in finite) or any(
            b != ROOT and b < a for a, b in zip(sizes, sizes[1:])
        ) or ROOT in sizes[:-1]:
            raise ValueError(
                "aggregation_node_sizes must be non-decreasing powers of two, 0 (the root) "
                f"only last; got {sizes}"
            )

    @property
    def is_segmentation(self) -> bool:
        return self.task != "cls"

    @property
    def encoder_widths(self) -> tuple[int, ...]:
        aw = self.aggregation_widths
        return aw[: len(aw) // 2] if self.is_segmentation else aw

    @property
    def decoder_widths(self) -> tuple[int, ...]:
        aw = self.aggregation_widths
        return aw[len(aw) // 2 :] if self.is_segmentation else ()

    def resolved_node_sizes(self) -> tuple[int, ...]:
        """Node size each aggregation encoder level max-pools into.

        Explicit ``aggregation_node_sizes`` win. Otherwise the aggregation reuses the
        feature-learning tree levels: encoder level a runs its MLP on the nodes of
        level a - 1 (points for a = 1) and pools into the nodes of receptive field
        r_a; for classification the last level pools into the root. With
        ``progressive=False`` every MLP runs on points and one max-pool over the whole
        cloud ends the encoder, as in PointNet.
        """
        n_enc = len(self.encoder_widths)
        if self.aggregation_node_sizes is not None:
            if len(self.aggregation_node_sizes) != n_enc:
                raise ValueError(
                    f"aggregation_node_sizes needs {n_enc} entries (one per encoder level), "
                    f"got {self.aggregation_node_sizes}"
                )
            return tuple(self.aggregation_node_sizes)
        if not self.progressive:
            return (1,) * (n_enc - 1) + (ROOT,)
        rf = self.receptive_fields
        if n_enc > len(rf) + (0 if self.is_segmentation else 1):
            raise ValueError(
                f"{n_enc} aggregation encoder levels but only {len(rf)} receptive fields: "
                "give aggregation_node_sizes explicitly"
            )
        if self.is_segmentation:
            return tuple(rf[:n_enc])
        return tuple(rf[: n_enc - 1]) + (ROOT,)

    @functools.cached_property
    def min_points(self) -> int:
        """Smallest N the network accepts: its largest region must fit (read on
        every forward call; the config is frozen, so it is worked out once)."""
        return max([*self.receptive_fields, *self.resolved_node_sizes()])

    def replace(self, **changes: Any) -> ContextNetConfig:
        return dataclasses.replace(self, **changes)


_SEG_PAPER = dict(
    receptive_fields=(32, 128, 512),
    aggregation_widths=(1024, 512, 256, 256, 512, 1024),
)
_TINY = dict(
    level_widths=((8, 8, 16, 16), (8, 8, 24, 24), (8, 8, 32, 32)),
    theta_widths=((8,), (12,), (16,)),
    value_widths=((16,), (24,), (32,)),
    fc_widths=(32, 32),
)

PRESETS: dict[str, dict[str, Any]] = {
    "paper_cls": dict(task="cls", num_classes=40, in_channels=3),
    "paper_partseg": dict(task="partseg", num_classes=50, in_channels=3, **_SEG_PAPER),
    "paper_semseg": dict(task="semseg", num_classes=13, in_channels=9, **_SEG_PAPER),
    "tiny_cls": dict(
        task="cls", num_classes=40, in_channels=3, receptive_fields=(4, 8, 16),
        aggregation_widths=(64, 48, 32), **_TINY,
    ),
    "tiny_partseg": dict(
        task="partseg", num_classes=50, in_channels=3, receptive_fields=(4, 16, 64),
        aggregation_widths=(64, 48, 32, 32, 48, 64), **_TINY,
    ),
    "tiny_semseg": dict(
        task="semseg", num_classes=13, in_channels=9, receptive_fields=(4, 16, 64),
        aggregation_widths=(64, 48, 32, 32, 48, 64), **_TINY,
    ),
}
# The paper's ablation baseline: "the vanilla PointNet, but utilizing the k-d tree
# partitioning to guide the feature learning stage" - all three components off.
_OFF = dict(local_cues=False, global_cues=False, progressive=False)
for _task in ("cls", "partseg", "semseg"):
    PRESETS[f"kd_baseline_{_task}"] = {**PRESETS[f"paper_{_task}"], **_OFF}
