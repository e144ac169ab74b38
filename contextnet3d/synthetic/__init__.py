"""Synthetic data in the real datasets' layouts, so that every pipeline runs (in
tests, benchmarks and demos) without the licensed datasets."""

from contextnet3d.synthetic.rooms import write_s3dis_tree

__all__ = ["write_s3dis_tree"]
