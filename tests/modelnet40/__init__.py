"""Specifications of ModelNet40 preparation and its Dataset (contextnet3d.modelnet40)."""
