"""Global contextual cue: non-local response between the regions of one level (eq. 3-4).

    z_i = (1 / C(x)) sum_j G(x_i, x_j) H(x_j),   G(x_i, x_j) = exp(theta(x_i)^T phi(x_j)),
    C(x) = sum_j G(x_i, x_j),

i and j run over the regions (k-d nodes) of a level, x is the region representation
g(Y). theta = phi (the paper wants G symmetric), so the weights are
softmax_j(theta_i . theta_j): normalising by the sum of exponentials *is* a softmax.
The region count M = N / r is small (8 to 128), so this is an M x M attention per
cloud, computed once per region, never per point.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from contextnet3d.layers.tree_linear import TreeLinear


def _mlp(in_channels: int, widths: Sequence[int], *, last_plain: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    c = in_channels
    for i, w in enumerate(widths):
        plain = last_plain and i == len(widths) - 1
        layers.append(TreeLinear([c], w, norm=not plain, act=not plain))
        c = w
    return nn.Sequential(*layers)


class _Single(nn.Module):
    """Adapts a TreeLinear stack to a single tensor."""

    def __init__(self, seq: nn.Sequential) -> None:
        super().__init__()
        self.seq = seq

    def forward(self, x: Tensor) -> Tensor:
        for layer in self.seq:
            x = layer([x])
        return x


class NonLocalRegions(nn.Module):
    """Embedded-Gaussian non-local response across the regions of a level.

    Args:
        channels: C of the region representations.
        theta_widths: MLP widths of the shared embedding theta = phi (paper: 64, 128,
            256 for the three levels, i.e. one layer of C / 2). The last layer is a
            plain linear map: an embedding for a dot product should not be clipped to
            the positive orthant by a ReLU.
        value_widths: MLP widths of H (paper: 128, 256, 512, i.e. one layer of C),
            each Linear -> BatchNorm -> ReLU like the other MLPs of the network.
        scaled: divide the logits by sqrt(embedding width) (not in the paper; off by
            default).

    The similarities, the softmax and the weighted sum run in float32 even under
    autocast: exp() of bf16 logits loses the ordering of close scores.
    """

    def __init__(
        self,
        channels: int,
        theta_widths: Sequence[int],
        value_widths: Sequence[int],
        *,
        scaled: bool = False,
    ) -> None:
        super().__init__()
        self.theta = _Single(_mlp(channels, theta_widths, last_plain=True))
        self.value = _Single(_mlp(channels, value_widths, last_plain=False))
        self.out_channels = int(value_widths[-1])
        self.scale = float(theta_widths[-1]) ** -0.5 if scaled else 1.0

    def forward(self, region: Tensor) -> Tensor:
        """Non-local response of every region.

        Args:
            region: (B, M, C) region representations of one level.

        Returns:
            (B, M, value_widths[-1]) responses z, in the input's dtype.
        """
        emb = self.theta(region)
        val = self.value(region)
        with torch.autocast(device_type=region.device.type, enabled=False):
            e = emb.float()
            logits = torch.bmm(e, e.transpose(1, 2))
            if self.scale != 1.0:
                logits = logits * self.scale
            weights = torch.softmax(logits, dim=-1)  # G / C(x), row i over regions j
            z = torch.bmm(weights, val.float())
        return z.to(val.dtype)
