"""Specifications of ShapeNet part preparation and its Dataset (contextnet3d.shapenet_part)."""
