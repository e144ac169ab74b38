"""The step between a prepared sample and the network: resampling to N = 2^D points,
augmentation, and k-d ordering.

A sample is a dict of numpy arrays: ``points`` (N, C) float32 with xyz in the first
three channels (then normals, colour or PointNet's S3DIS channels), optionally
``labels`` (N,) per point, and per-sample entries (``label``, ``category``) that
travel unchanged. Every transform is a callable ``(sample, rng) -> sample`` taking a
``numpy.random.Generator``: the caller derives the generator from (run seed, epoch,
sample index) (:func:`sample_rng`), so augmentation is reproducible whatever the
number of loader workers or processes, and a resumed run draws the same values.

Per-point arrays (``points``, ``labels``) are gathered together whenever a transform
reorders or resamples points, so labels always stay with their points.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from contextnet3d import _native

Sample = dict[str, Any]
Transform = Callable[[Sample, np.random.Generator], Sample]

#: Entries of a sample that hold one value per point.
PER_POINT = ("points", "labels")
_AXES = {"x": 0, "y": 1, "z": 2}


def sample_rng(seed: int, epoch: int, index: int) -> np.random.Generator:
    """The generator of one sample of one epoch: a pure function of its arguments."""
    return np.random.default_rng((seed, epoch, index))


def gather_points(sample: Sample, order: npt.NDArray[np.int64]) -> Sample:
    """The sample with every per-point array taken at ``order``."""
    out = dict(sample)
    for key in PER_POINT:
        if key in out:
            out[key] = out[key][order]
    return out


@dataclass(frozen=True)
class Compose:
    """Applies transforms in order."""

    transforms: Sequence[Transform]

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        for transform in self.transforms:
            sample = transform(sample, rng)
        return sample


@dataclass(frozen=True)
class Resample:
    """Brings a sample to ``num_points`` points with the native ``resample``
    (``mode="no-replacement"``: distinct points when there are enough, all points
    plus evenly spread copies when there are too few)."""

    num_points: int
    mode: Literal["no-replacement", "pointnet"] = "no-replacement"

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        n = len(sample["points"])
        if n == 0:
            raise ValueError("a sample with no points cannot be resampled; drop it from the dataset")
        if n == self.num_points:
            return sample
        seed = int(rng.integers(0, 2**63 - 1))
        order = _native.resample(n, self.num_points, seed=seed, mode=self.mode)
        return gather_points(sample, order)


@dataclass(frozen=True)
class RandomRotation:
    """Rotation by a uniform angle about ``axis`` (PointNet: the up axis of its
    ModelNet40 files, y; the paper writes z). Rotates xyz and, when the points carry
    normals (``normals=True``, channels 3:6), the normals with them."""

    axis: str = "y"
    normals: bool = False

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        angle = rng.uniform(0.0, 2.0 * np.pi)
        c, s = np.cos(angle), np.sin(angle)
        k = _AXES[self.axis]
        i, j = [a for a in range(3) if a != k]
        rotation = np.eye(3)
        rotation[i, i], rotation[i, j], rotation[j, i], rotation[j, j] = c, -s, s, c
        points = np.array(sample["points"], dtype=np.float32)
        points[:, :3] = points[:, :3] @ rotation.T.astype(np.float32)
        if self.normals:
            points[:, 3:6] = points[:, 3:6] @ rotation.T.astype(np.float32)
        return {**sample, "points": points}


@dataclass(frozen=True)
class RandomScale:
    """Scales xyz by one factor drawn uniformly from [low, high] (segmentation)."""

    low: float = 0.8
    high: float = 1.25

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        points = np.array(sample["points"], dtype=np.float32)
        points[:, :3] *= np.float32(rng.uniform(self.low, self.high))
        return {**sample, "points": points}


@dataclass(frozen=True)
class Jitter:
    """Adds N(0, sigma^2) noise clipped to [-clip, clip] to xyz (PointNet: 0.01, 0.05)."""

    sigma: float = 0.01
    clip: float = 0.05

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        points = np.array(sample["points"], dtype=np.float32)
        noise = np.clip(self.sigma * rng.standard_normal((len(points), 3)), -self.clip, self.clip)
        points[:, :3] += noise.astype(np.float32)
        return {**sample, "points": points}


@dataclass(frozen=True)
class KDOrder:
    """Puts the points in balanced k-d tree order (the native ``kd_order``), built
    on xyz alone (channels 0:3): the order 3DContextNet's levels are read from.
    Comes last, after every transform that moves points."""

    def __call__(self, sample: Sample, rng: np.random.Generator) -> Sample:
        xyz = np.ascontiguousarray(sample["points"][:, :3], dtype=np.float32)
        return gather_points(sample, _native.kd_order(xyz))


def training_pipeline(
    num_points: int,
    *,
    rotate: str | None = None,
    normals: bool = False,
    scale: tuple[float, float] | None = None,
    jitter: tuple[float, float] | None = None,
) -> Compose:
    """Resample -> rotate -> scale -> jitter -> k-d order, each step only when asked.

    Args:
        num_points: points per sample (a power of two).
        rotate: axis (``"x"``, ``"y"``, ``"z"``) of a random rotation, or None.
        normals: the points carry normals in channels 3:6 (rotated with xyz).
        scale: (low, high) of a random scale, or None.
        jitter: (sigma, clip) of the jitter, or None.
    """
    steps: list[Transform] = [Resample(num_points)]
    if rotate is not None:
        if rotate not in _AXES:
            raise ValueError(f"rotation axis must be 'x', 'y' or 'z', got {rotate!r}")
        steps.append(RandomRotation(rotate, normals=normals))
    if scale is not None:
        steps.append(RandomScale(*scale))
    if jitter is not None:
        steps.append(Jitter(*jitter))
    steps.append(KDOrder())
    return Compose(steps)


def evaluation_pipeline(num_points: int) -> Compose:
    """Resample -> k-d order: what evaluation feeds the network (no augmentation)."""
    return Compose([Resample(num_points), KDOrder()])
