"""Specifications of S3DIS preparation (contextnet3d.s3dis, contextnet3d-blocks)."""
