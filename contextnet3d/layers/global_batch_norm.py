"""BatchNorm over the global batch of a multi-process run, on any device.

Data-parallel training splits each batch over the processes; a plain BatchNorm then
normalises with the statistics of each process's share, so K processes do not train
the network one process would with the same global batch. ``nn.SyncBatchNorm`` fixes
that on GPUs only (it refuses CPU tensors), so this layer does the same for gloo
runs on CPUs: each process's per-channel count, mean and centred sum of squares are
combined over the processes (with gradients) before normalising. Outside training, or in a single process, it is a plain BatchNorm1d.
"""

from __future__ import annotations

import torch
import torch.distributed as dist
from torch import Tensor, nn


class _AllReduceSum(torch.autograd.Function):
    """Sum over the processes, differentiable: every process's loss depends on the
    sum, so the gradient reaching each input is the sum of the gradients."""

    @staticmethod
    def forward(ctx: object, x: Tensor) -> Tensor:
        x = x.clone()
        dist.all_reduce(x, op=dist.ReduceOp.SUM)
        return x

    @staticmethod
    def backward(ctx: object, grad: Tensor) -> Tensor:
        grad = grad.clone()
        dist.all_reduce(grad, op=dist.ReduceOp.SUM)
        return grad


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
        # Each process's count, mean and centred sum of squares, combined by Chan's
        # parallel formula: as precise as one process's BatchNorm, where the sum of
        # squares minus the squared sum loses digits to cancellation. One all-reduce
        # of a (processes, 2C + 1) table, each process filling its own row.
        rank, size = dist.get_rank(), dist.get_world_size()
        local_mean = xf.mean(0)
        local_m2 = ((xf - local_mean) ** 2).sum(0)
        row = torch.cat([local_mean, local_m2, xf.new_tensor([float(x.shape[0])])])
        table = torch.zeros(size, 2 * c + 1, dtype=xf.dtype, device=x.device)
        table = table.index_copy(0, torch.tensor([rank], device=x.device), row[None])
        table = _AllReduceSum.apply(table)
        means, m2s, counts = table[:, :c], table[:, c : 2 * c], table[:, 2 * c :]
        count = counts.sum()
        mean = (counts * means).sum(0) / count
        var = (m2s.sum(0) + (counts * (means - mean) ** 2).sum(0)) / count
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
