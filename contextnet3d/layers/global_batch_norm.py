"""BatchNorm over the global batch of a multi-process run, on any device.

Data-parallel training splits each batch over the processes; a plain BatchNorm then
normalises with the statistics of each process's share, so K processes do not train
the network one process would with the same global batch. ``nn.SyncBatchNorm`` fixes
that on GPUs only (it refuses CPU tensors), so this layer does the same for gloo
runs on CPUs: the per-channel sum, sum of squares and count are summed over the
processes (with gradients, through ``torch.distributed.nn.all_reduce``) before
normalising. Outside training, or in a single process, it is a plain BatchNorm1d.
"""

from __future__ import annotations

import torch
import torch.distributed as dist
import torch.distributed.nn as dist_nn
from torch import Tensor, nn


class GlobalBatchNorm1d(nn.BatchNorm1d):
    """``nn.BatchNorm1d`` on (R, C) rows whose training statistics are those of the
    rows of every process together."""

    def forward(self, x: Tensor) -> Tensor:
        if not (self.training and dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1):
            return super().forward(x)
        if x.dim() != 2:
            raise ValueError(f"GlobalBatchNorm1d expects (rows, channels), got shape {tuple(x.shape)}")
        c = x.shape[1]
        xf = x.float()
        # One all-reduce for all three statistics (a sync point per layer).
        local = torch.cat([xf.sum(0), (xf * xf).sum(0), xf.new_tensor([float(x.shape[0])])])
        total = dist_nn.all_reduce(local)
        count = total[-1]
        mean = total[:c] / count
        var = (total[c : 2 * c] / count - mean * mean).clamp_min(0.0)
        if self.running_mean is not None and self.running_var is not None:
            with torch.no_grad():
                momentum = 0.1 if self.momentum is None else self.momentum
                unbiased = var * (count / (count - 1).clamp_min(1.0))
                self.running_mean.lerp_(mean.to(self.running_mean.dtype), momentum)
                self.running_var.lerp_(unbiased.to(self.running_var.dtype), momentum)
                if self.num_batches_tracked is not None:
                    self.num_batches_tracked.add_(1)
        y = (xf - mean) * torch.rsqrt(var + self.eps)
        if self.affine:
            y = y * self.weight + self.bias
        return y.to(x.dtype)


def use_global_batch_norm(module: nn.Module) -> nn.Module:
    """Replaces every ``nn.BatchNorm1d`` in ``module`` (in place) by a
    :class:`GlobalBatchNorm1d` sharing its parameters and statistics."""
    for name, child in module.named_children():
        if type(child) is nn.BatchNorm1d:
            replacement = GlobalBatchNorm1d(
                child.num_features, child.eps, child.momentum, child.affine, child.track_running_stats,
                device=child.weight.device if child.affine else None,
            )  # fmt: skip
            replacement.load_state_dict(child.state_dict())
            if child.affine:
                replacement.weight, replacement.bias = child.weight, child.bias
            setattr(module, name, replacement)
        else:
            use_global_batch_norm(child)
    return module
