"""S3DIS preparation: raw rooms to training blocks, in the Rust core.

- :func:`load_room` reads a raw room folder (parallel, repairing the known
  faults of real copies, reporting every repair);
- :func:`room_blocks` cuts a room into PointNet-style blocks whose points map
  back to the room's points; :func:`random_blocks` draws blocks at random
  places instead, for training, and :class:`RandomBlockSampler` draws them
  again and again from a cell index built once;
- :func:`prepare` / :func:`collect` prepare a whole tree (resumable, atomic
  writes, a Parquet manifest): the Rust core's preparation loop, the same as
  the ``contextnet3d-blocks`` CLI's (docs/preparation.md); block parameters
  are a :class:`BlockOptions`;
- :func:`export_hdf5` / :func:`import_hdf5` convert to and from PointNet's
  HDF5 layout (h5py, the ``hdf5`` extra).
"""

from contextnet3d.blocks import BlockOptions
from contextnet3d.s3dis.blocks import Blocks, RandomBlockSampler, random_blocks, room_blocks
from contextnet3d.s3dis.hdf5 import HDF5Blocks, export_hdf5, import_hdf5
from contextnet3d.s3dis.prepare import (
    Preparation,
    PreparedBlocks,
    collect,
    load_manifest,
    prepare,
    read_room_file,
    read_shard,
)
from contextnet3d.s3dis.room import CLASSES, ReportEntry, Room, load_room

__all__ = [
    "CLASSES",
    "BlockOptions",
    "Blocks",
    "HDF5Blocks",
    "Preparation",
    "RandomBlockSampler",
    "PreparedBlocks",
    "ReportEntry",
    "Room",
    "collect",
    "export_hdf5",
    "import_hdf5",
    "load_manifest",
    "load_room",
    "prepare",
    "random_blocks",
    "read_room_file",
    "read_shard",
    "room_blocks",
]
