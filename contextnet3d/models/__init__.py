"""Networks: 3DContextNet (``contextnet``) and the PointNet baselines (``pointnet``)."""

from contextnet3d.models.config import PRESETS, ROOT, ContextNetConfig
from contextnet3d.models.contextnet import ContextNet3D, FeatureLevel, TreeAggregation
from contextnet3d.models.factory import build_model, list_models, model_config
from contextnet3d.models.pointnet import PointNetCls, PointNetPartSeg, PointNetSemSeg

__all__ = [
    "PRESETS",
    "ROOT",
    "ContextNet3D",
    "ContextNetConfig",
    "FeatureLevel",
    "PointNetCls",
    "PointNetPartSeg",
    "PointNetSemSeg",
    "TreeAggregation",
    "build_model",
    "list_models",
    "model_config",
]
