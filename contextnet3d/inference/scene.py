"""Labelling every original point of a scene: the overlapping blocks of
:mod:`contextnet3d.inference.cover`, each pass fed to the network in k-d order,
batched, and the softmax probabilities averaged per original point."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import torch

from contextnet3d import _native
from contextnet3d.inference.cover import CoverOptions, cover_scene
from contextnet3d.inference.features import Features, pass_batch
from contextnet3d.inference.predictor import CheckpointMismatch, Predictor


#: The frame of checkpoints that do not record theirs (written before it was):
#: PointNet's centring and its 1 m blocks, what inference always assumed then.
UNRECORDED_FEATURES: Features = "pointnet"
UNRECORDED_BLOCK_SIZE = 1.0


@dataclass(frozen=True)
class PredictOptions:
    """How a scene is covered and fed to the network.

    Attributes:
        block_size: block side in metres; None: the training blocks' side as the
            checkpoint records it (1.0 where it does not).
        stride: distance between block origins (0.5: about four blocks see each point).
        batch_size: passes per forward call.
        seed: seeds each block's shuffle, so a run can be repeated exactly.
        features: ``pointnet`` or ``centered``, as the training blocks were
            prepared (``contextnet3d prepare s3dis --features``); None: what the
            checkpoint records (pointnet where it does not).
        probabilities: also return the (N, classes) averaged probabilities.
        progress: a tqdm bar over the batches.
    """

    block_size: float | None = None
    stride: float = 0.5
    batch_size: int = 16
    seed: int = 0
    features: Features | None = None
    probabilities: bool = True
    progress: bool = False

    def __post_init__(self) -> None:
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")
        if self.features not in (None, "pointnet", "centered"):
            raise ValueError(f"features must be 'pointnet' or 'centered', got {self.features!r}")

    def for_predictor(self, predictor: Predictor) -> PredictOptions:
        """These options with the block frame filled in from what the checkpoint
        records: a network sees blocks cut and centred as in training, or not at all.

        Raises:
            CheckpointMismatch: a ``features`` or ``block_size`` given that
                differs from the checkpoint's, naming both.
        """
        frame: dict[str, Any] = {}
        for name, default in (("features", UNRECORDED_FEATURES), ("block_size", UNRECORDED_BLOCK_SIZE)):
            given, recorded = getattr(self, name), getattr(predictor, name)
            if given is not None and recorded is not None and given != recorded:
                flag = "--" + name.replace("_", "-")
                raise CheckpointMismatch(
                    f"{flag} {given} asked for, but the network of {predictor.source} was trained on blocks "
                    f"with {name} {recorded}; leave {flag} out to use the checkpoint's"
                )
            frame[name] = given if given is not None else recorded if recorded is not None else default
        return dataclasses.replace(self, **frame)

    def frame(self) -> tuple[Features, float]:
        """``(features, block_size)`` of options resolved by :meth:`for_predictor`."""
        if self.features is None or self.block_size is None:
            raise RuntimeError("PredictOptions.frame() of options not resolved by for_predictor")
        return self.features, self.block_size

    def cover(self, num_point: int) -> CoverOptions:
        block_size = UNRECORDED_BLOCK_SIZE if self.block_size is None else self.block_size
        return CoverOptions(block_size=block_size, stride=self.stride, num_point=num_point, seed=self.seed)


@dataclass(frozen=True, eq=False)
class ScenePrediction:
    """The labels of every point of a scene, in the scene's point order.

    Attributes:
        labels: int64 (N,), the most probable class of each point.
        probabilities: float32 (N, classes), the mean softmax over the passes that
            saw the point, or None when not asked for.
        class_names: the network's classes (``labels`` index them).
        num_blocks: blocks covering the scene.
        num_passes: forward passes (one block may need several).
    """

    labels: npt.NDArray[np.int64]
    probabilities: npt.NDArray[np.float32] | None
    class_names: list[str]
    num_blocks: int
    num_passes: int

    def __len__(self) -> int:
        return int(self.labels.shape[0])


@dataclass(frozen=True, eq=False)
class SceneArrays:
    """What inference reads of a scene, whatever it came from.

    Attributes:
        xyz: float32 (N, 3) shifted to the scene's minimum corner.
        xy64: float64 (N, 2), the same x, y in float64 (block membership).
        rgb: uint8 (N, 3) or None.
        labels: int64 (N,) ground truth, or None.
        name: for messages (the file it came from).
    """

    xyz: npt.NDArray[np.float32]
    xy64: npt.NDArray[np.float64]
    rgb: npt.NDArray[np.uint8] | None
    labels: npt.NDArray[np.int64] | None
    name: str


def _colour8(rgb: Any) -> npt.NDArray[np.uint8] | None:
    if rgb is None:
        return None
    rgb = np.asarray(rgb)
    if rgb.dtype == np.uint8:
        return rgb
    if np.issubdtype(rgb.dtype, np.integer):
        # 16-bit colour (LAS): files that store 8-bit values in it are kept as they are.
        return (rgb // 257 if rgb.max(initial=0) > 255 else rgb).astype(np.uint8)
    return np.clip(np.rint(np.asarray(rgb, np.float64) * 255.0), 0, 255).astype(np.uint8)


def scene_arrays(scene: Any, name: str | None = None) -> SceneArrays:
    """The arrays of a ``contextnet3d.scenes.Scene``, an S3DIS ``Room`` or any
    object with ``xyz`` (shifted float32), optional ``xy64``, ``rgb`` and
    ``labels`` (or ``label``).

    Args:
        scene: the scene.
        name: what messages call it (default: its ``path``, ``name`` or repr).
    """
    if isinstance(scene, SceneArrays):
        return scene
    xyz = np.ascontiguousarray(scene.xyz, dtype=np.float32)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"a scene's xyz must be (N, 3), got shape {xyz.shape}")
    xy64 = getattr(scene, "xy64", None)
    xy64 = xyz[:, :2].astype(np.float64) if xy64 is None else np.ascontiguousarray(xy64, dtype=np.float64)
    labels = getattr(scene, "labels", None)
    if labels is None:
        labels = getattr(scene, "label", None)
    label_name = name or str(getattr(scene, "path", None) or getattr(scene, "name", None) or "scene")
    return SceneArrays(
        xyz=xyz,
        xy64=xy64,
        rgb=_colour8(getattr(scene, "rgb", None)),
        labels=None if labels is None else np.asarray(labels).astype(np.int64),
        name=label_name,
    )


def accumulate_probabilities(
    predictor: Predictor,
    arrays: SceneArrays,
    options: PredictOptions,
    *,
    feature_maxima: npt.NDArray[np.float64],
    grid_maxima: npt.NDArray[np.float64],
    core: npt.NDArray[np.bool_] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int, int]:
    """Sums of the softmax over the passes that saw each point, and their counts.

    Args:
        predictor: the network.
        arrays: the points (a whole scene, or a tile with its halo).
        options: covering and batching.
        feature_maxima: the whole scene's xyz maxima (the last three channels).
        grid_maxima: the whole scene's (x, y) maxima (the grid's extent).
        core: only the blocks holding one of these points (a tile's core), or all.

    Returns:
        ``(sums float64 (N, classes), counts float64 (N,), blocks, passes)``;
        summed in pass order, so a tile holding every point of its blocks sums
        exactly as the whole scene does.
    """
    from tqdm.auto import tqdm

    options = options.for_predictor(predictor)
    features, block_size = options.frame()
    cover = cover_scene(arrays.xy64, grid_maxima, options.cover(predictor.num_point), core=core)
    n_points, n_classes = len(arrays.xyz), predictor.num_classes
    sums = np.zeros((n_points, n_classes), dtype=np.float64)
    counts = np.zeros(n_points, dtype=np.float64)
    origins = cover.origins[cover.pass_block]
    batch = options.batch_size
    starts = range(0, cover.num_passes, batch)
    for start in tqdm(starts, desc="passes", unit="batch", disable=not options.progress, leave=False):
        stop = min(start + batch, cover.num_passes)
        # Every forward call has the same shape (the last batch is padded with
        # its final pass): a pass's output then does not depend on which
        # batch it fell in, and a tiled run matches an untiled one exactly.
        take = np.minimum(np.arange(start, start + batch), cover.num_passes - 1)
        points, index, weight = pass_batch(
            arrays.xyz, arrays.rgb, feature_maxima, cover.pass_points[take], cover.pass_weights[take], origins[take],
            block_size=block_size, channels=predictor.channels, features=features,
        )  # fmt: skip
        probabilities = predictor.probabilities(torch.from_numpy(points)).numpy()
        real = stop - start
        # Summed in float64, slot after slot in pass order (the Rust core's
        # accumulate), so a point's passes add up alike in any tiling.
        _native.accumulate_passes(
            sums, counts, index[:real].reshape(-1), probabilities[:real].reshape(-1, n_classes), weight[:real].reshape(-1)
        )
    return sums, counts, len(cover), cover.num_passes


def predict_scene(predictor: Predictor, scene: Any, options: PredictOptions | None = None) -> ScenePrediction:
    """Labels every point of a scene.

    Args:
        predictor: the network and its input contract (:meth:`Predictor.from_checkpoint`).
        scene: a ``contextnet3d.scenes.Scene``, an S3DIS ``Room`` or a :class:`SceneArrays`.
        options: covering, batching, seed.

    Raises:
        CheckpointMismatch: the scene lacks colour the network needs.
    """
    options = (options or PredictOptions()).for_predictor(predictor)
    arrays = scene_arrays(scene)
    predictor.check_input(arrays.name, has_colour=arrays.rgb is not None)
    if len(arrays.xyz) == 0:
        raise ValueError(f"{arrays.name} has no points to label")
    feature_maxima = arrays.xyz.max(axis=0).astype(np.float64)
    grid_maxima = arrays.xy64.max(axis=0)
    sums, counts, blocks, passes = accumulate_probabilities(
        predictor, arrays, options, feature_maxima=feature_maxima, grid_maxima=grid_maxima
    )
    return finish_prediction(sums, counts, predictor.class_names, blocks, passes, keep=options.probabilities)


def finish_prediction(
    sums: npt.NDArray[np.float64],
    counts: npt.NDArray[np.float64],
    class_names: list[str],
    blocks: int,
    passes: int,
    *,
    keep: bool,
) -> ScenePrediction:
    """Mean probabilities and labels from sums and counts.

    Raises:
        RuntimeError: a point no pass saw (a covering fault, never a user's).
    """
    unseen = np.flatnonzero(counts == 0)
    if len(unseen):
        raise RuntimeError(f"{len(unseen)} points were in no block (first: {unseen[0]}); please report this")
    mean = (sums / counts[:, None]).astype(np.float32)
    return ScenePrediction(
        labels=mean.argmax(axis=1).astype(np.int64),
        probabilities=mean if keep else None,
        class_names=list(class_names),
        num_blocks=blocks,
        num_passes=passes,
    )
