"""3DContextNet (Zeng & Gevers): k-d tree guided hierarchical learning of point clouds.

Input: B clouds of N = 2^D points in balanced k-d order (``contextnet3d.kd_order``),
channels last, (B, N, C). A tree level of r points per node is the view
(B, N / r, r, C); features of a level are kept at the level's own resolution and are
broadcast to the points only inside the next matrix product (``TreeLinear``).

See docs/architecture.md for each element of the paper beside the code here.
"""

from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor, nn

from contextnet3d.layers.dense_level import DenseLevelMLP
from contextnet3d.layers.inputs import category_one_hot, check_points
from contextnet3d.layers.non_local import NonLocalRegions
from contextnet3d.layers.recalibration import RegionRecalibration
from contextnet3d.layers.tree_linear import TreeLinear
from contextnet3d.layers.tree_ops import tree_max_pool
from contextnet3d.models.config import ROOT, ContextNetConfig


class FeatureLevel(nn.Module):
    """One level of the feature-learning stage (paper section 3.2).

    Dense shared MLP per point -> region representation g(Y) by max-pooling each k-d
    node of ``receptive_field`` points -> local cue (eq. 2) and global cue (eq. 3-4),
    both from g(Y). Passes on, per point: the (recalibrated) point feature, g(Y) and
    the non-local response z of its region, as three parts at their own resolution.

    Args:
        in_channels: channels of the parts of the level input (points first).
        receptive_field: points per region r.
        widths: dense MLP widths; y has widths[-1] channels.
        theta_widths: embedding MLP of the non-local cue.
        value_widths: H MLP of the non-local cue.
        local_cues: apply eq. 2.
        global_cues: compute eq. 3-4.
        pass_region_representation: pass g(Y) on.
        gate: gating form of eq. 2.
        gate_reduction: SE ratio.
        attention_scale: scale the non-local logits by 1 / sqrt(d).
    """

    def __init__(
        self,
        in_channels: Sequence[int],
        receptive_field: int,
        widths: Sequence[int],
        theta_widths: Sequence[int],
        value_widths: Sequence[int],
        *,
        local_cues: bool,
        global_cues: bool,
        pass_region_representation: bool,
        gate: str,
        gate_reduction: int,
        attention_scale: bool,
    ) -> None:
        super().__init__()
        self.receptive_field = int(receptive_field)
        self.mlp = DenseLevelMLP(in_channels, widths)
        c = self.mlp.out_channels
        self.recalibration = (
            RegionRecalibration(c, gate, gate_reduction) if local_cues else None  # type: ignore[arg-type]
        )
        self.non_local = (
            NonLocalRegions(c, theta_widths, value_widths, scaled=attention_scale)
            if global_cues
            else None
        )
        self.pass_region_representation = pass_region_representation
        out = [c]
        if pass_region_representation:
            out.append(c)
        if self.non_local is not None:
            out.append(self.non_local.out_channels)
        self.out_channels = tuple(out)

    def forward(self, parts: Sequence[Tensor]) -> list[Tensor]:
        """One feature-learning level.

        Args:
            parts: level input, (B, N, C_0) point part first, then region parts
                (B, N / s, C_i) of the previous level.

        Returns:
            [(B, N, C) point features, (B, N / r, C) g(Y) if passed on,
            (B, N / r, C_z) non-local responses if global cues are on].
        """
        y = self.mlp(parts)
        b, n, c = y.shape
        r = self.receptive_field
        region = tree_max_pool(y, r)  # g(Y): (B, M, C), M = N / r
        if self.recalibration is not None:
            gate = self.recalibration(region)
            y = (y.view(b, n // r, r, c) * gate.unsqueeze(2)).view(b, n, c)
        out = [y]
        if self.pass_region_representation:
            out.append(region)
        if self.non_local is not None:
            out.append(self.non_local(region))
        return out


class TreeAggregation(nn.Module):
    """Feature aggregation stage (paper section 3.3): MLP + max-pool along the k-d tree.

    Encoder level a runs a shared MLP layer on the nodes of its input and max-pools
    groups of them into the nodes of ``node_sizes[a]`` points (0 = the root): "the
    representation vector of a non-leaf node ... is computed from its children nodes
    by MLPs and the symmetric function". Segmentation adds the mirrored decoder: each
    decoder layer reads the deeper output (one vector per coarse node, broadcast by
    ``TreeLinear``) and the matching encoder output (skip connection) and runs at that
    encoder level's resolution, back to every point.

    Args:
        in_channels: channels of the parts coming from feature learning.
        encoder_widths: one MLP width per encoder level.
        decoder_widths: one width per decoder level (empty for classification).
        node_sizes: node size each encoder level pools into (``ROOT`` = 0 = all points).
    """

    def __init__(
        self,
        in_channels: Sequence[int],
        encoder_widths: Sequence[int],
        decoder_widths: Sequence[int],
        node_sizes: Sequence[int],
    ) -> None:
        super().__init__()
        if decoder_widths and len(decoder_widths) != len(encoder_widths):
            raise ValueError("the decoder needs one level per encoder level")
        self.node_sizes = tuple(node_sizes)
        enc = []
        c_in: Sequence[int] = in_channels
        for w in encoder_widths:
            enc.append(TreeLinear(c_in, w))
            c_in = [w]
        self.encoder = nn.ModuleList(enc)
        dec = []
        deeper = encoder_widths[-1]
        for w, skip in zip(decoder_widths, reversed(encoder_widths)):
            dec.append(TreeLinear([deeper, skip], w))
            deeper = w
        self.decoder = nn.ModuleList(dec)
        self.out_channels = decoder_widths[-1] if decoder_widths else encoder_widths[-1]

    def forward(self, parts: Sequence[Tensor], n_points: int) -> Tensor:
        """Aggregates along the tree.

        Args:
            parts: feature-learning output parts (B, N / s_i, C_i), points first.
            n_points: N.

        Returns:
            (B, N, C_out) for segmentation, (B, 1, C_out) the global signature for
            classification.
        """
        inputs: list[Tensor] = list(parts)
        node = 1  # points per node of the current resolution
        skips: list[Tensor] = []
        for layer, target in zip(self.encoder, self.node_sizes):
            e = layer(inputs)
            skips.append(e)
            target = n_points if target == ROOT else target
            inputs = [tree_max_pool(e, target // node)]
            node = target
        x = inputs[0]
        for layer, skip in zip(self.decoder, reversed(skips)):
            x = layer([x, skip])
        return x


class ContextNet3D(nn.Module):
    """3DContextNet for classification, semantic or part segmentation.

    Args:
        config: the full configuration (see ``ContextNetConfig``; presets in
            ``contextnet3d.models.build_model``).
    """

    def __init__(self, config: ContextNetConfig) -> None:
        super().__init__()
        self.config = cfg = config
        levels = []
        parts: Sequence[int] = [cfg.in_channels]
        for r, w, tw, vw in zip(
            cfg.receptive_fields, cfg.level_widths, cfg.theta_widths, cfg.value_widths
        ):
            level = FeatureLevel(
                parts, r, w, tw, vw,
                local_cues=cfg.local_cues,
                global_cues=cfg.global_cues,
                pass_region_representation=cfg.pass_region_representation,
                gate=cfg.gate,
                gate_reduction=cfg.gate_reduction,
                attention_scale=cfg.attention_scale,
            )
            levels.append(level)
            parts = level.out_channels
        self.levels = nn.ModuleList(levels)
        self.aggregation = TreeAggregation(
            parts, cfg.encoder_widths, cfg.decoder_widths, cfg.resolved_node_sizes()
        )
        fcs = []
        c: list[int] = [self.aggregation.out_channels]
        if cfg.task == "partseg":
            c.append(cfg.num_categories)  # the one-hot category, PointNet style
        for width in cfg.fc_widths:
            fcs.append(TreeLinear(c, width))
            c = [width]
        self.fcs = nn.ModuleList(fcs)
        self.dropout = nn.Dropout(cfg.dropout)
        self.classifier = TreeLinear(c, cfg.num_classes, norm=False, act=False)

    def forward(self, points: Tensor, category: Tensor | None = None) -> Tensor:
        """Logits.

        Args:
            points: (B, N, in_channels) in k-d order, N = 2^D >= ``config.min_points``.
            category: (B,) int64 object category, required for part segmentation.

        Returns:
            (B, num_classes) for ``cls``; (B, N, num_classes) for ``semseg`` / ``partseg``.
        """
        cfg = self.config
        check_points(
            points,
            cfg.in_channels,
            cfg.min_points,
            model=f"ContextNet3D({cfg.task})",
            dtype=self.classifier.weights[0].dtype,
        )
        extra: list[Tensor] = []
        if cfg.task == "partseg":
            extra.append(self._one_hot(category, points))
        elif category is not None:
            raise ValueError(f"category is only used by part segmentation, not {cfg.task!r}")
        n = points.shape[1]
        parts: list[Tensor] = [points]
        for level in self.levels:
            parts = level(parts)
        features = [self.aggregation(parts, n), *extra]
        for fc in self.fcs:
            features = [self.dropout(fc(features))]
        logits = self.classifier(features)
        return logits[:, 0] if cfg.task == "cls" else logits

    def _one_hot(self, category: Tensor | None, points: Tensor) -> Tensor:
        return category_one_hot(category, points, self.config.num_categories)

