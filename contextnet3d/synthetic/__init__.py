"""Synthetic data in the real datasets' layouts, so that every pipeline runs (in
tests, benchmarks and the demo) without the licensed datasets.

- :func:`write_synthetic_s3dis`: indoor rooms with the 13 S3DIS classes, as a
  scanner sees them, in S3DIS's raw layout (:mod:`.indoor`, :mod:`.writer`);
- :func:`write_synthetic_modelnet`: OFF meshes of several shape classes in
  ModelNet40's mesh layout (:mod:`.shapes`);
- :func:`write_synthetic_shapenet_part`: part-labelled point files in the ShapeNet
  part layout (:mod:`.shapes`);
- :func:`write_s3dis_tree`: the small box world of the older tests (:mod:`.rooms`);
- :func:`uniform_room`, :func:`write_uniform_room`: points uniform in a box, as
  many as asked, for the speed benchmarks and the block-edge tests (:mod:`.uniform`).
"""

from contextnet3d.synthetic.indoor import generate_room
from contextnet3d.synthetic.rooms import write_s3dis_tree
from contextnet3d.synthetic.shapes import write_synthetic_modelnet, write_synthetic_shapenet_part
from contextnet3d.synthetic.uniform import uniform_room, write_uniform_room
from contextnet3d.synthetic.writer import write_synthetic_s3dis

__all__ = [
    "generate_room",
    "uniform_room",
    "write_s3dis_tree",
    "write_synthetic_modelnet",
    "write_synthetic_s3dis",
    "write_synthetic_shapenet_part",
    "write_uniform_room",
]
