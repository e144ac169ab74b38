"""Readers for point-cloud and mesh file formats."""

from contextnet3d.io.off import read_off

__all__ = ["read_off"]
