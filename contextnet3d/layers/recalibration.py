"""Local contextual cue: adaptive feature recalibration per region (paper eq. 2).

    y~_i = sigma(g(Y)) * y_i,   i = 1..m,   Y = {y_1..y_m} the points of one region,

with g the max-pool region representation. The paper says "a gating function is used
with a sigmoid activation to capture the feature-wise dependencies" and cites SENets,
but eq. 2 writes no learned map between g(Y) and the sigmoid. Three readings:

- ``"se"`` (default): SENet's excitation, sigmoid(W2 relu(W1 g(Y))), W1 reducing the
  channels by ``reduction``. Only a learned map can model dependencies *between*
  features, which the text claims; this is what the cited paper does.
- ``"linear"``: sigmoid(W g(Y) + b), one full layer.
- ``"identity"``: eq. 2 literally, sigmoid(g(Y)), no parameters. Since y >= 0 after a
  ReLU the gate then lies in [0.5, 1).
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor, nn

GateKind = Literal["se", "linear", "identity"]


class RegionRecalibration(nn.Module):
    """Computes the per-region, per-channel gate sigma(gate(g(Y))) of eq. 2.

    Args:
        channels: C, channels of the point features y and of g(Y).
        gate: ``"se"``, ``"linear"`` or ``"identity"`` (see the module docstring).
        reduction: SE bottleneck ratio; hidden width max(C // reduction, 4).
    """

    def __init__(self, channels: int, gate: GateKind = "se", reduction: int = 16) -> None:
        super().__init__()
        self.gate = gate
        self.fn: nn.Module
        if gate == "se":
            hidden = max(channels // reduction, 4)
            self.fn = nn.Sequential(
                nn.Linear(channels, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, channels)
            )
        elif gate == "linear":
            self.fn = nn.Linear(channels, channels)
        elif gate == "identity":
            self.fn = nn.Identity()
        else:
            raise ValueError(f"gate must be 'se', 'linear' or 'identity', got {gate!r}")

    def forward(self, region: Tensor) -> Tensor:
        """Gate from the region representation.

        Args:
            region: (B, M, C) max-pooled region representations g(Y).

        Returns:
            (B, M, C) gates in (0, 1); multiply each region's points by them.
        """
        return torch.sigmoid(self.fn(region))
