"""Vanilla PointNet (Qi et al. 2017) without T-Nets: the baselines of the paper's tables.

Written from the published architecture: a shared MLP (64, 64, 64, 128, 1024) per
point, max-pool over the cloud, then
- classification: FC 512 -> FC 256 -> classes, dropout 0.3 after each FC layer
  (PointNet keeps 70 %);
- semantic segmentation: the global feature through FC 256 -> FC 128, broadcast to
  every point beside its 1024-d feature, MLP 512 -> 256, dropout 0.3, classes;
- part segmentation: a shared MLP (64, 128, 128, 512, 2048) whose every layer's
  output is kept, max-pool of the last; each point's five features beside the
  2048-d global feature and the one-hot object category, MLP 256 -> 256 -> 128,
  dropout 0.2, parts.
Channels last, same layers as 3DContextNet (``TreeLinear``) so the comparison is fair.
"""

from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor, nn

from contextnet3d.layers.tree_linear import TreeLinear
from contextnet3d.layers.tree_ops import tree_max_pool
from contextnet3d.layers.inputs import category_one_hot, check_count, check_points


def _stack(c_in: int, widths: Sequence[int]) -> tuple[nn.ModuleList, int]:
    layers = []
    for w in widths:
        layers.append(TreeLinear([c_in], w))
        c_in = w
    return nn.ModuleList(layers), c_in


class PointNetCls(nn.Module):
    """PointNet classification (no T-Nets).

    Args:
        num_classes: output classes.
        in_channels: channels per point.
        point_widths: shared per-point MLP.
        fc_widths: fully connected layers on the global feature.
        dropout: after each fully connected layer.
    """

    def __init__(
        self,
        num_classes: int,
        in_channels: int = 3,
        point_widths: Sequence[int] = (64, 64, 64, 128, 1024),
        fc_widths: Sequence[int] = (512, 256),
        dropout: float = 0.3,
    ) -> None:
        super().__init__()
        num_classes = check_count(num_classes, "num_classes")
        in_channels = check_count(in_channels, "in_channels")
        self.in_channels = in_channels
        self.point_mlp, c = _stack(in_channels, point_widths)
        self.fcs, c = _stack(c, fc_widths)
        self.dropout = nn.Dropout(dropout)
        self.classifier = TreeLinear([c], num_classes, norm=False, act=False)

    def forward(self, points: Tensor) -> Tensor:
        """Args: points (B, N, C). Returns: (B, num_classes) logits."""
        check_points(
            points, self.in_channels, 1, model="PointNetCls", dtype=self.classifier.weights[0].dtype
        )
        x = points
        for layer in self.point_mlp:
            x = layer([x])
        x = tree_max_pool(x, x.shape[1])  # (B, 1, 1024)
        for layer in self.fcs:
            x = self.dropout(layer([x]))
        return self.classifier([x])[:, 0]


class PointNetSemSeg(nn.Module):
    """PointNet semantic segmentation (no T-Nets).

    Args:
        num_classes: output classes per point.
        in_channels: channels per point (9 for S3DIS blocks).
        point_widths: shared per-point MLP; its last output is the point feature.
        global_widths: FC layers on the max-pooled global feature.
        seg_widths: shared MLP on [point feature, global feature].
        dropout: before the classifier.
    """

    def __init__(
        self,
        num_classes: int,
        in_channels: int = 9,
        point_widths: Sequence[int] = (64, 64, 64, 128, 1024),
        global_widths: Sequence[int] = (256, 128),
        seg_widths: Sequence[int] = (512, 256),
        dropout: float = 0.3,
    ) -> None:
        super().__init__()
        num_classes = check_count(num_classes, "num_classes")
        in_channels = check_count(in_channels, "in_channels")
        self.in_channels = in_channels
        self.point_mlp, c_point = _stack(in_channels, point_widths)
        self.global_mlp, c_global = _stack(c_point, global_widths)
        seg = [TreeLinear([c_point, c_global], seg_widths[0])]
        seg_rest, c = _stack(seg_widths[0], seg_widths[1:])
        self.seg_mlp = nn.ModuleList([*seg, *seg_rest])
        self.dropout = nn.Dropout(dropout)
        self.classifier = TreeLinear([c], num_classes, norm=False, act=False)

    def forward(self, points: Tensor) -> Tensor:
        """Args: points (B, N, C). Returns: (B, N, num_classes) logits."""
        check_points(
            points, self.in_channels, 1, model="PointNetSemSeg", dtype=self.classifier.weights[0].dtype
        )
        x = points
        for layer in self.point_mlp:
            x = layer([x])
        g = tree_max_pool(x, x.shape[1])
        for layer in self.global_mlp:
            g = layer([g])
        x = self.seg_mlp[0]([x, g])  # the global part is multiplied once per cloud
        for layer in self.seg_mlp[1:]:
            x = layer([x])
        return self.classifier([self.dropout(x)])


class PointNetPartSeg(nn.Module):
    """PointNet part segmentation (no T-Nets), for ShapeNet part.

    Args:
        num_classes: part labels (50 for ShapeNet part).
        in_channels: channels per point.
        point_widths: shared per-point MLP; every layer's output is a skip to the
            segmentation MLP, and the last one is max-pooled into the global feature.
        seg_widths: shared MLP on [the skips, global feature, one-hot category].
        num_categories: object categories (16 for ShapeNet part).
        dropout: before the classifier.
    """

    def __init__(
        self,
        num_classes: int,
        in_channels: int = 3,
        point_widths: Sequence[int] = (64, 128, 128, 512, 2048),
        seg_widths: Sequence[int] = (256, 256, 128),
        num_categories: int = 16,
        dropout: float = 0.2,
    ) -> None:
        super().__init__()
        num_classes = check_count(num_classes, "num_classes")
        in_channels = check_count(in_channels, "in_channels")
        self.in_channels = in_channels
        self.num_categories = num_categories = check_count(num_categories, "num_categories")
        self.point_mlp, c_global = _stack(in_channels, point_widths)
        # The global feature and the category are one vector per cloud: their
        # products are taken once per cloud, not once per point.
        seg = [TreeLinear([*point_widths, c_global, num_categories], seg_widths[0])]
        seg_rest, c = _stack(seg_widths[0], seg_widths[1:])
        self.seg_mlp = nn.ModuleList([*seg, *seg_rest])
        self.dropout = nn.Dropout(dropout)
        self.classifier = TreeLinear([c], num_classes, norm=False, act=False)

    def forward(self, points: Tensor, category: Tensor | None = None) -> Tensor:
        """Args: points (B, N, C); category (B,) int64 object category.
        Returns: (B, N, num_classes) logits."""
        check_points(
            points, self.in_channels, 1, model="PointNetPartSeg", dtype=self.classifier.weights[0].dtype
        )
        one_hot = category_one_hot(category, points, self.num_categories)
        skips = []
        x = points
        for layer in self.point_mlp:
            x = layer([x])
            skips.append(x)
        g = tree_max_pool(x, x.shape[1])
        x = self.seg_mlp[0]([*skips, g, one_hot])
        for layer in self.seg_mlp[1:]:
            x = layer([x])
        return self.classifier([self.dropout(x)])
