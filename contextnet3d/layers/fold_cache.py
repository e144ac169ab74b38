"""Keeping a layer's BatchNorm-folded weights between inference calls.

In eval mode every layer folds its BatchNorm into the weights before the product.
Recomputing that on every call costs a few small kernels per layer, which is most of
a batch-1 forward on a GPU; this keeps the folded tensors while nothing they depend
on has changed. "Changed" is read off the sources themselves: their storage, dtype,
device and version counter (bumped by every in-place write: an optimizer step,
``load_state_dict``, ``.copy_``, BatchNorm statistics updated in training), so there
is nothing for the user to keep in sync.

The cache is used only where gradients are off (``torch.no_grad`` or
``torch.inference_mode``): with gradients on, the folded weights must be recomputed
so that autograd sees them come from the parameters. It is skipped under
``torch.compile`` / ``torch.export`` tracing, which folds at trace time anyway.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from typing import TypeVar

import torch
from torch import Tensor, nn

T = TypeVar("T")


def _key(sources: Sequence[Tensor], extra: Hashable) -> tuple[Hashable, ...]:
    return (extra, *((t.data_ptr(), t._version, t.dtype, t.device, tuple(t.shape)) for t in sources))


class FoldCache:
    """One layer's folded weights, valid for the sources they were computed from."""

    def __init__(self) -> None:
        self._key: tuple[Hashable, ...] | None = None
        self._value: object = None

    def get(self, sources: Sequence[Tensor], extra: Hashable, compute: Callable[[], T]) -> T:
        """``compute()``, or its kept result while ``sources`` and ``extra`` are unchanged."""
        if torch.is_grad_enabled() or torch.compiler.is_compiling():
            return compute()
        key = _key(sources, extra)
        if key != self._key:
            self._value, self._key = compute(), key
        return self._value  # type: ignore[return-value]

    def clear(self) -> None:
        self._key, self._value = None, None


def batch_norm_sources(norms: Sequence[nn.BatchNorm1d]) -> list[Tensor]:
    """The tensors a BatchNorm fold reads: affine parameters and running statistics."""
    return [t for n in norms for t in (n.weight, n.bias, n.running_mean, n.running_var) if t is not None]
