"""ShapeNet part segmentation data: preparation and the torch ``Dataset``.

- :func:`prepare_shapenet_part` parses the
  ``shapenetcore_partanno_segmentation_benchmark_v0_normal`` layout once into
  memory-mappable ``.npy`` files with a Parquet manifest, checking every part
  id against its category (``contextnet3d prepare shapenet-part``);
- :class:`ShapeNetPart` serves a prepared split (train, val, test, trainval):
  every point of a shape, its global part ids and its category;
- :data:`CATEGORY_PARTS`: the 16 categories and their part ids (50 in all).

The Dataset is imported on first use: preparing does not load torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from contextnet3d.shapenet_part.categories import (
    CATEGORIES,
    CATEGORY_PARTS,
    NUM_CATEGORIES,
    NUM_PARTS,
    category_of_part,
)
from contextnet3d.shapenet_part.prepare import ShapeNetPartPreparation, prepare_shapenet_part

if TYPE_CHECKING:
    from contextnet3d.shapenet_part.dataset import ShapeNetPart

__all__ = [
    "CATEGORIES",
    "CATEGORY_PARTS",
    "NUM_CATEGORIES",
    "NUM_PARTS",
    "ShapeNetPart",
    "ShapeNetPartPreparation",
    "category_of_part",
    "prepare_shapenet_part",
]


def __getattr__(name: str) -> Any:
    if name == "ShapeNetPart":
        from contextnet3d.shapenet_part.dataset import ShapeNetPart

        return ShapeNetPart
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
