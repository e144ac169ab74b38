"""contextnet3d: 3DContextNet with fast native point-cloud preprocessing.

The native kernels (Rust, parallel, GIL released) are re-exported here; their
signatures and documentation live in ``_native.pyi``.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _distribution_version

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

try:
    # One place: the workspace version in Cargo.toml, which maturin writes into
    # the package metadata and clap into ``contextnet3d-blocks --version``.
    __version__ = _distribution_version("contextnet3d")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "__version__",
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
