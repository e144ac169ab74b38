"""ModelNet40 classification data: preparation and the torch ``Dataset``.

- :func:`prepare_modelnet40` parses ``modelnet40_normal_resampled``, PointNet's
  ``modelnet40_ply_hdf5_2048`` or ModelNet40's OFF meshes (sampled on their
  surface) once into memory-mappable ``.npy`` files with a Parquet manifest;
  resumable, atomic writes (``contextnet3d prepare modelnet40``);
- :class:`ModelNet40` serves a prepared split: the first ``num_points``
  points of each shape in the unit sphere, with or without normals.

The Dataset is imported on first use: preparing (and its worker processes)
does not load torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from contextnet3d.modelnet40.prepare import ModelNet40Preparation, find_layout, prepare_modelnet40

if TYPE_CHECKING:
    from contextnet3d.modelnet40.dataset import ModelNet40, unit_sphere

__all__ = ["ModelNet40", "ModelNet40Preparation", "find_layout", "prepare_modelnet40", "unit_sphere"]


def __getattr__(name: str) -> Any:
    if name in ("ModelNet40", "unit_sphere"):
        from contextnet3d.modelnet40 import dataset

        return getattr(dataset, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
