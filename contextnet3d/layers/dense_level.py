"""The shared MLP of one feature-learning level, with DenseNet-style connections.

Paper, section 3.2: "layers at the same level are connected ... with each other by
concatenating all corresponding point features together", sizes (64, 64, 128, 128) -
(64, 64, 256, 256) - (64, 64, 512, 512) in section 3.4. Layer k therefore sees
cat(level input, h_1, ..., h_{k-1}) and the level's point feature y is h_K.

No concatenation is formed. Each source (a part of the level input, or a layer output
h_j) is multiplied once by the stacked weights of every layer that reads it; layer k
sums its slices. Region-level parts of the input are multiplied once per region.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from contextnet3d.layers.tree_linear import (
    accumulate_matmul_,
    folded_batch_norm,
    normalize_activate,
)
from contextnet3d.layers.fold_cache import FoldCache, batch_norm_sources
from contextnet3d.layers.tree_ops import broadcast_add_


class DenseLevelMLP(nn.Module):
    """K layers Linear -> BatchNorm -> ReLU, layer k fed by the input and all earlier layers.

    Args:
        in_channels: channels of each part of the level input (point features first,
            then region features), in the order of the concatenation they stand for.
        widths: output channels of the K layers, e.g. (64, 64, 128, 128).

    Parameters are stored per source: ``source_weights[i]`` has shape
    (sum of widths of the layers reading source i, channels of source i); sources are
    the input parts, then h_1 ... h_{K-1}. ``layer_weight(k)`` gives the weight of the
    equivalent nn.Linear over the concatenation.
    """

    def __init__(self, in_channels: Sequence[int], widths: Sequence[int]) -> None:
        super().__init__()
        self.in_channels = tuple(int(c) for c in in_channels)
        self.widths = tuple(int(w) for w in widths)
        if not self.widths or min(self.widths) < 1 or min(self.in_channels) < 1:
            raise ValueError(f"bad DenseLevelMLP sizes: in={in_channels}, widths={widths}")
        k = len(self.widths)
        # Source i (input parts: first layer 0; h_j: first layer j + 1) feeds layers
        # first_layer..K-1; its weights for those layers are stacked along dim 0.
        self.first_layer = [0] * len(self.in_channels) + list(range(1, k))
        src_channels = list(self.in_channels) + list(self.widths[:-1])
        self.source_weights = nn.ParameterList(
            [
                nn.Parameter(torch.empty(sum(self.widths[first:]), c))
                for first, c in zip(self.first_layer, src_channels)
            ]
        )
        self.norms = nn.ModuleList([nn.BatchNorm1d(w) for w in self.widths])
        self.fold_cache = FoldCache()
        # Source src's weight stacks the rows of layers first_layer[src] .. K-1.
        self._row_slices = {
            (src, k): slice(sum(self.widths[first:k]), sum(self.widths[first : k + 1]))
            for src, first in enumerate(self.first_layer)
            for k in range(first, len(self.widths))
        }
        self.reset_parameters()

    @property
    def out_channels(self) -> int:
        return self.widths[-1]

    def layer_in_channels(self, k: int) -> int:
        return sum(self.in_channels) + sum(self.widths[:k])

    def reset_parameters(self) -> None:
        # nn.Linear's default per layer (fan_in = that layer's concatenated width).
        for src, first in enumerate(self.first_layer):
            w = self.source_weights[src]
            row = 0
            with torch.no_grad():
                for k in range(first, len(self.widths)):
                    bound = 1.0 / math.sqrt(self.layer_in_channels(k))
                    w[row : row + self.widths[k]].uniform_(-bound, bound)
                    row += self.widths[k]

    def _norm(self, k: int) -> nn.BatchNorm1d:
        norm = self.norms[k]
        assert isinstance(norm, nn.BatchNorm1d)
        return norm

    def _rows(self, src: int, k: int) -> slice:
        """Layer k's rows of source ``src``'s stacked weight (taken per forward call,
        so worked out once in ``__init__``)."""
        return self._row_slices[src, k]

    def layer_weight(self, k: int) -> Tensor:
        """(widths[k], layer_in_channels(k)): layer k's weight over cat(input, h_1..h_{k-1})."""
        blocks = [
            self.source_weights[src][self._rows(src, k)]
            for src, first in enumerate(self.first_layer)
            if first <= k
        ]
        return torch.cat(blocks, dim=1)

    def forward(self, parts: Sequence[Tensor]) -> Tensor:
        """Runs the level's MLP.

        Args:
            parts: level input, tensors (B, N / s_i, C_i) matching ``in_channels``; the
                finest part (s = 1, points) must come first.

        Returns:
            (B, N, widths[-1]): y, the last layer's output per point.
        """
        if len(parts) != len(self.in_channels):
            raise ValueError(f"DenseLevelMLP expects {len(self.in_channels)} parts, got {len(parts)}")
        k_layers = len(self.widths)
        weights: list[Tensor] = list(self.source_weights)
        bias: Tensor | None = None
        if not self.training:
            # Inference: fold every BatchNorm into the rows of the layer it follows;
            # the shifts become one bias for all K layers.
            def fold() -> tuple[list[Tensor], Tensor]:
                scales, shifts = zip(*(folded_batch_norm(self._norm(k)) for k in range(k_layers)))
                folded = [w * torch.cat(scales[first:])[:, None] for w, first in zip(weights, self.first_layer)]
                return folded, torch.cat(shifts)

            norms = [self._norm(k) for k in range(k_layers)]
            sources = [*weights, *batch_norm_sources(norms)]
            weights, bias = self.fold_cache.get(sources, tuple(n.eps for n in norms), fold)
        points = parts[0]
        b, n, _ = points.shape
        n_in = len(self.in_channels)
        # Region parts: one product per region for all K layers at once, summed at the
        # coarse level (the bias is added there too), broadcast inside each layer.
        coarse: Tensor | None = None
        for length in sorted({p.shape[1] for p in parts[1:]}):
            acc: Tensor | None = None
            for p, w in zip(parts[1:], weights[1:n_in]):
                if p.shape[1] == length:
                    acc = F.linear(p, w) if acc is None else acc + F.linear(p, w)
            assert acc is not None
            coarse = acc if coarse is None else broadcast_add_(acc, coarse)
        if bias is not None:
            bias = bias.to(points.dtype)
            coarse = bias.view(1, 1, -1) if coarse is None else coarse + bias
        sources = [points.reshape(b * n, -1)]
        h: Tensor | None = None
        col = 0
        for k in range(k_layers):
            w_k = self.widths[k]
            # Layer k over cat(input, h_1..h_{k-1}) as a sum of products, accumulated
            # in place by the matrix multiply itself (beta = 1): no concatenation.
            acc2d = sources[0] @ weights[0][self._rows(0, k)].t()
            for j in range(1, k + 1):
                w = weights[n_in + j - 1][self._rows(n_in + j - 1, k)]
                accumulate_matmul_(acc2d, sources[j], w)
            pre = acc2d.view(b, n, w_k)
            if coarse is not None:
                pre = broadcast_add_(pre, coarse[..., col : col + w_k])
            col += w_k
            norm = self._norm(k) if self.training else None
            h = normalize_activate(pre, norm, True)
            if k + 1 < k_layers:
                sources.append(h.reshape(b * n, w_k))
        assert h is not None
        return h

    def extra_repr(self) -> str:
        return f"in_channels={self.in_channels}, widths={self.widths}"
