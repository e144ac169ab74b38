"""Building blocks of 3DContextNet, one concept per module.

Every block works channels-last on k-d ordered features: a tensor of shape
(B, N / s, C) holds one C-vector per k-d tree node of s points, so moving between tree
levels is a reshape (no neighbour search, no gather). ``inputs`` holds the checks every
network makes at its edges (constructor sizes, input points, the part-segmentation
category).
"""

from contextnet3d.layers.dense_level import DenseLevelMLP
from contextnet3d.layers.fold_cache import FoldCache
from contextnet3d.layers.inputs import category_one_hot, check_count, check_points, is_pow2
from contextnet3d.layers.non_local import NonLocalRegions
from contextnet3d.layers.recalibration import RegionRecalibration
from contextnet3d.layers.tree_linear import TreeLinear
from contextnet3d.layers.tree_ops import broadcast_add_, tree_max_pool

__all__ = [
    "DenseLevelMLP",
    "FoldCache",
    "NonLocalRegions",
    "RegionRecalibration",
    "TreeLinear",
    "broadcast_add_",
    "category_one_hot",
    "check_count",
    "check_points",
    "is_pow2",
    "tree_max_pool",
]
