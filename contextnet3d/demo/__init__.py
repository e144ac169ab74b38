"""``contextnet3d demo``: the whole system on synthetic rooms in minutes - Rust
preparation, 3DContextNet and PointNet trained side by side for the same budget,
every held-out point labelled, a report with tables, curves and pictures."""

from contextnet3d.demo.pipeline import DemoSettings, Recipe, run_demo

__all__ = ["DemoSettings", "Recipe", "run_demo"]
