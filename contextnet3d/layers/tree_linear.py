"""A shared linear layer (+ BatchNorm + ReLU) over features that live at several tree levels.

The paper concatenates point features with the features of the regions that contain
them (section 3.2: "both the local and global features are concatenated with the
corresponding points"). A linear layer over a concatenation is the sum of linear layers
over its parts, so a region's part is multiplied once per region, not once per point,
and the result is broadcast-added to the points of that region. Nothing is concatenated
and nothing is multiplied twice; the function is exactly Linear(cat(parts)).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from contextnet3d.layers.fold_cache import FoldCache, batch_norm_sources
from contextnet3d.layers.tree_ops import broadcast_add_


def folded_batch_norm(norm: nn.BatchNorm1d) -> tuple[Tensor, Tensor]:
    """Inference-time (scale, shift) of a BatchNorm: bn(x) = x * scale + shift."""
    assert norm.running_var is not None and norm.running_mean is not None
    scale = torch.rsqrt(norm.running_var + norm.eps)
    if norm.weight is not None:
        scale = scale * norm.weight
    shift = -norm.running_mean * scale
    if norm.bias is not None:
        shift = shift + norm.bias
    return scale, shift


def accumulate_matmul_(acc: Tensor, x: Tensor, weight: Tensor) -> Tensor:
    """acc += x @ weight.T in place, by the matrix multiply itself (beta = 1).

    Args:
        acc: (R, out) accumulator, the output of an earlier product.
        x: (R, in).
        weight: (out, in).

    In-place ops are not autocast: operands take the accumulator's dtype, which is
    the autocast dtype when the accumulator came from an autocast product.
    """
    if x.dtype != acc.dtype:
        x = x.to(acc.dtype)
    return acc.addmm_(x, weight.to(acc.dtype).t())


def normalize_activate(x: Tensor, norm: nn.BatchNorm1d | None, act: bool) -> Tensor:
    """Training-mode BatchNorm over every point (channels last), then ReLU."""
    if norm is not None:
        c = x.shape[-1]
        x = norm(x.reshape(-1, c)).view(x.shape)
    if act:
        x = torch.relu_(x)
    return x


class TreeLinear(nn.Module):
    """Linear(cat(parts)) -> BatchNorm -> ReLU, where parts live at different tree levels.

    Args:
        in_channels: channels of each input part, in the order of the concatenation
            this layer stands for.
        out_features: output channels.
        norm: BatchNorm after the linear map (then the linear map has no bias).
        act: ReLU at the end.

    With the module in eval mode the BatchNorm is folded into the weights and bias, so
    inference is matrix multiplications, broadcast additions and a ReLU; without
    gradients the folded weights are kept between calls (``fold_cache``).
    """

    def __init__(
        self,
        in_channels: Sequence[int],
        out_features: int,
        *,
        norm: bool = True,
        act: bool = True,
    ) -> None:
        super().__init__()
        if not in_channels or min(in_channels) < 1:
            raise ValueError(f"TreeLinear needs parts with >= 1 channel, got {list(in_channels)}")
        self.in_channels = tuple(int(c) for c in in_channels)
        self.out_features = int(out_features)
        self.weights = nn.ParameterList(
            [nn.Parameter(torch.empty(out_features, c)) for c in self.in_channels]
        )
        self.norm = nn.BatchNorm1d(out_features) if norm else None
        self.bias = None if norm else nn.Parameter(torch.empty(out_features))
        self.act = act
        self.fold_cache = FoldCache()
        self.reset_parameters()

    def reset_parameters(self) -> None:
        # nn.Linear's default initialisation with fan_in = the concatenated width.
        bound = 1.0 / math.sqrt(sum(self.in_channels))
        for w in self.weights:
            nn.init.uniform_(w, -bound, bound)
        if self.bias is not None:
            nn.init.uniform_(self.bias, -bound, bound)

    @property
    def weight(self) -> Tensor:
        """(out_features, sum(in_channels)): the weight of the equivalent nn.Linear."""
        return torch.cat(list(self.weights), dim=1)

    def effective_weights(self) -> tuple[list[Tensor], Tensor | None]:
        """Weights per part and bias, with the BatchNorm folded in when in eval mode."""
        weights = list(self.weights)
        norm = self.norm
        if norm is not None and not self.training:

            def fold() -> tuple[list[Tensor], Tensor | None]:
                scale, shift = folded_batch_norm(norm)
                return [w * scale[:, None] for w in weights], shift

            sources = [*weights, *batch_norm_sources([norm])]
            return self.fold_cache.get(sources, norm.eps, fold)
        return weights, self.bias

    def forward(self, parts: Sequence[Tensor]) -> Tensor:
        """Linear over the concatenation of ``parts`` along the tree.

        Args:
            parts: tensors (B, N / s_i, C_i), one per entry of ``in_channels``; s_i the
                node size of part i. Parts at the same length share a tree level.

        Returns:
            (B, N / min(s_i), out_features): one vector per node of the finest part.
        """
        if len(parts) != len(self.in_channels):
            raise ValueError(f"TreeLinear expects {len(self.in_channels)} parts, got {len(parts)}")
        weights, bias = self.effective_weights()
        # Coarsest level first: its contribution (and the bias) is computed once per
        # node and broadcast into the finer levels.
        levels = sorted({p.shape[1] for p in parts})
        out: Tensor | None = None
        for length in levels:
            acc: Tensor | None = None
            for p, w in zip(parts, weights):
                if p.shape[1] != length:
                    continue
                if acc is None:
                    acc = F.linear(p, w)
                else:  # sum of products accumulated by the multiply itself (beta = 1)
                    b = p.shape[0]
                    acc = accumulate_matmul_(acc.view(-1, w.shape[0]), p.reshape(-1, w.shape[1]), w)
                    acc = acc.view(b, length, -1)
            assert acc is not None
            if out is None:
                if bias is not None:
                    acc = acc + bias.to(acc.dtype)
            else:
                acc = broadcast_add_(acc, out)
            out = acc
        assert out is not None
        norm = self.norm if self.training else None
        return normalize_activate(out, norm, self.act)

    def extra_repr(self) -> str:
        return f"in_channels={self.in_channels}, out_features={self.out_features}, act={self.act}"
