"""Building blocks of 3DContextNet, one concept per module.

Every block works channels-last on k-d ordered features: a tensor of shape
(B, N / s, C) holds one C-vector per k-d tree node of s points, so moving between tree
levels is a reshape (no neighbour search, no gather).
"""

from contextnet3d.layers.dense_level import DenseLevelMLP
from contextnet3d.layers.fold_cache import FoldCache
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
    "tree_max_pool",
]
