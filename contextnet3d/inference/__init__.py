"""Whole-scene inference: a trained segmentation network labels every original
point of a scan.

- :class:`Predictor` loads a checkpoint (model in eval mode, its channel set,
  points per pass, classes);
- :func:`predict_scene` covers a scene with overlapping blocks
  (:func:`cover_scene`), feeds every pass in k-d order and averages the
  probabilities per point;
- :func:`label_files` labels files and writes their outputs into a resumable run
  folder (``contextnet3d predict``), tile by tile for scans larger than memory.
"""

from contextnet3d.inference.cover import Cover, CoverOptions, cover_scene
from contextnet3d.inference.files import InputScene, label_files, read_input
from contextnet3d.inference.predictor import CheckpointMismatch, Predictor
from contextnet3d.inference.scene import PredictOptions, SceneArrays, ScenePrediction, predict_scene

__all__ = [
    "CheckpointMismatch",
    "Cover",
    "CoverOptions",
    "InputScene",
    "PredictOptions",
    "Predictor",
    "SceneArrays",
    "ScenePrediction",
    "cover_scene",
    "label_files",
    "predict_scene",
    "read_input",
]
