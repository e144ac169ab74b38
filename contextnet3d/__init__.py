"""contextnet3d: 3DContextNet with fast native point-cloud preprocessing.

The native kernels (Rust, parallel, GIL released) are re-exported here; their
signatures and documentation live in ``_native.pyi``.
"""

from contextnet3d._native import (
    DataFormatError,
    farthest_point_sample,
    kd_order,
    num_threads,
    resample,
    sample_surface,
    set_num_threads,
)
from contextnet3d.scenes import Scene, SceneReader, read_scene, write_las_with_labels, write_ply

__all__ = [
    "DataFormatError",
    "farthest_point_sample",
    "kd_order",
    "num_threads",
    "resample",
    "sample_surface",
    "set_num_threads",
    "Scene",
    "SceneReader",
    "read_scene",
    "write_las_with_labels",
    "write_ply",
]
