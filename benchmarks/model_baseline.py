"""The straightforward 3DContextNet: what the paper's text translates to line by line.

Channels first, Conv1d(kernel 1) layers, torch.cat at every dense connection and at
every per-level join (region features expanded to every point and concatenated), the
BatchNorm as a separate op. It computes exactly the function of
``contextnet3d.models.ContextNet3D`` (``load_from`` copies the weights), so it is the
yardstick of the speed targets and an independent reference for the tests. It lives
outside the package on purpose: nothing of the fast path is shared.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from contextnet3d.models import ROOT, ContextNet3D, ContextNetConfig


class ConvBN(nn.Module):
    def __init__(self, c_in: int, c_out: int, *, norm: bool = True, act: bool = True) -> None:
        super().__init__()
        self.conv = nn.Conv1d(c_in, c_out, 1, bias=not norm)
        self.bn = nn.BatchNorm1d(c_out) if norm else None
        self.act = act

    def forward(self, x: Tensor) -> Tensor:  # (B, C, N)
        x = self.conv(x)
        if self.bn is not None:
            x = self.bn(x)
        return F.relu(x) if self.act else x

    def load(self, fast: nn.Module) -> None:
        """Copies a TreeLinear (weight over the concatenation) into this layer."""
        with torch.no_grad():
            self.conv.weight.copy_(fast.weight[:, :, None])
            if self.conv.bias is not None:
                self.conv.bias.copy_(fast.bias)
        if self.bn is not None:
            self.bn.load_state_dict(fast.norm.state_dict())


def expand(region: Tensor, n: int) -> Tensor:
    """(B, C, M) region features -> (B, C, N): each repeated over its N / M points."""
    b, c, m = region.shape
    return region.unsqueeze(-1).expand(b, c, m, n // m).reshape(b, c, n)


class StraightLevel(nn.Module):
    def __init__(self, c_in: int, r: int, widths, theta, value, cfg: ContextNetConfig) -> None:
        super().__init__()
        self.r = r
        self.cfg = cfg
        layers, c = [], c_in
        for w in widths:
            layers.append(ConvBN(c, w))
            c += w
        self.layers = nn.ModuleList(layers)
        cy = widths[-1]
        self.gate = None
        if cfg.local_cues:
            if cfg.gate == "se":
                hid = max(cy // cfg.gate_reduction, 4)
                self.gate = nn.Sequential(nn.Conv1d(cy, hid, 1), nn.ReLU(), nn.Conv1d(hid, cy, 1))
            elif cfg.gate == "linear":
                self.gate = nn.Conv1d(cy, cy, 1)
            else:
                self.gate = nn.Identity()
        self.theta = self.value = None
        if cfg.global_cues:
            t, c = [], cy
            for i, w in enumerate(theta):
                last = i == len(theta) - 1
                t.append(ConvBN(c, w, norm=not last, act=not last))
                c = w
            v, c = [], cy
            for w in value:
                v.append(ConvBN(c, w))
                c = w
            self.theta, self.value = nn.Sequential(*t), nn.Sequential(*v)
        self.out_channels = cy * (1 + cfg.pass_region_representation) + (
            value[-1] if cfg.global_cues else 0
        )

    def forward(self, x: Tensor) -> Tensor:  # (B, C_in, N) -> (B, C_out, N)
        feats = [x]
        for layer in self.layers:
            feats.append(layer(torch.cat(feats, dim=1)))
        y = feats[-1]
        b, c, n = y.shape
        g = y.view(b, c, n // self.r, self.r).amax(-1)
        if self.gate is not None:
            s = torch.sigmoid(self.gate(g))
            y = y * expand(s, n)
        outs = [y]
        if self.cfg.pass_region_representation:
            outs.append(expand(g, n))
        if self.theta is not None:
            e = self.theta(g).float()  # (B, D, M)
            w = torch.softmax(e.transpose(1, 2) @ e * self._scale(e), dim=-1)
            z = (self.value(g).float() @ w.transpose(1, 2)).to(y.dtype)
            outs.append(expand(z, n))
        return torch.cat(outs, dim=1)

    def _scale(self, e: Tensor) -> float:
        return e.shape[1] ** -0.5 if self.cfg.attention_scale else 1.0

    def load(self, fast: nn.Module) -> None:
        for k, layer in enumerate(self.layers):
            with torch.no_grad():
                layer.conv.weight.copy_(fast.mlp.layer_weight(k)[:, :, None])
            layer.bn.load_state_dict(fast.mlp.norms[k].state_dict())
        if self.gate is not None and fast.recalibration is not None:
            src = [m for m in fast.recalibration.fn.modules() if isinstance(m, nn.Linear)]
            dst = [m for m in self.gate.modules() if isinstance(m, nn.Conv1d)]
            for s, d in zip(src, dst):
                with torch.no_grad():
                    d.weight.copy_(s.weight[:, :, None])
                    d.bias.copy_(s.bias)
        if self.theta is not None:
            for d, s in zip(self.theta, fast.non_local.theta.seq):
                d.load(s)
            for d, s in zip(self.value, fast.non_local.value.seq):
                d.load(s)


class StraightContextNet(nn.Module):
    """3DContextNet, channels first, concatenating everything. Same config, same function."""

    def __init__(self, cfg: ContextNetConfig) -> None:
        super().__init__()
        self.cfg = cfg
        levels, c = [], cfg.in_channels
        for r, w, t, v in zip(cfg.receptive_fields, cfg.level_widths, cfg.theta_widths, cfg.value_widths):
            levels.append(StraightLevel(c, r, w, t, v, cfg))
            c = levels[-1].out_channels
        self.levels = nn.ModuleList(levels)
        enc = []
        for w in cfg.encoder_widths:
            enc.append(ConvBN(c, w))
            c = w
        self.encoder = nn.ModuleList(enc)
        dec = []
        for w, skip in zip(cfg.decoder_widths, reversed(cfg.encoder_widths)):
            dec.append(ConvBN(c + skip, w))
            c = w
        self.decoder = nn.ModuleList(dec)
        if cfg.task == "partseg":
            c += cfg.num_categories
        fcs = []
        for w in cfg.fc_widths:
            fcs.append(ConvBN(c, w))
            c = w
        self.fcs = nn.ModuleList(fcs)
        self.dropout = nn.Dropout(cfg.dropout)
        self.classifier = ConvBN(c, cfg.num_classes, norm=False, act=False)

    def forward(self, points: Tensor, category: Tensor | None = None) -> Tensor:
        """points (B, N, C) like the fast model; transposed to (B, C, N) once."""
        cfg = self.cfg
        x = points.transpose(1, 2).contiguous()
        n = x.shape[-1]
        for level in self.levels:
            x = level(x)
        skips, node = [], 1
        for layer, target in zip(self.encoder, cfg.resolved_node_sizes()):
            e = layer(x)
            skips.append(e)
            target = n if target == ROOT else target
            b, c, m = e.shape
            fan = target // node
            x = e.view(b, c, m // fan, fan).amax(-1)
            node = target
        for layer, skip in zip(self.decoder, reversed(skips)):
            x = layer(torch.cat([expand(x, skip.shape[-1]), skip], dim=1))
        if cfg.task == "partseg":
            assert category is not None
            onehot = F.one_hot(category, cfg.num_categories).to(x.dtype)[:, :, None]
            x = torch.cat([x, onehot.expand(-1, -1, x.shape[-1])], dim=1)
        for fc in self.fcs:
            x = self.dropout(fc(x))
        logits = self.classifier(x)  # (B, classes, N')
        return logits[:, :, 0] if cfg.task == "cls" else logits.transpose(1, 2)

    def load_from(self, fast: ContextNet3D) -> StraightContextNet:
        """Copies every weight and BatchNorm statistic of the fast model."""
        for d, s in zip(self.levels, fast.levels):
            d.load(s)
        for d, s in zip(self.encoder, fast.aggregation.encoder):
            d.load(s)
        for d, s in zip(self.decoder, fast.aggregation.decoder):
            d.load(s)
        for d, s in zip(self.fcs, fast.fcs):
            d.load(s)
        self.classifier.load(fast.classifier)
        return self
