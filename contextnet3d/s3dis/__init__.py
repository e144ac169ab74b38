"""S3DIS preparation: raw rooms to training blocks, in the Rust core.

- :func:`load_room` reads a raw room folder (parallel, repairing the known
  faults of real copies, reporting every repair);
- :func:`room_blocks` cuts a room into PointNet-style blocks whose points map
  back to the room's points.
"""

from contextnet3d.s3dis.blocks import Blocks, room_blocks
from contextnet3d.s3dis.room import CLASSES, ReportEntry, Room, load_room

__all__ = [
    "CLASSES",
    "Blocks",
    "ReportEntry",
    "Room",
    "load_room",
    "room_blocks",
]
