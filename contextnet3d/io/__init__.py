"""Readers for point-cloud and mesh file formats, and atomic file writes."""

from contextnet3d.io.atomic import write_atomically
from contextnet3d.io.off import read_off

__all__ = ["read_off", "write_atomically"]
