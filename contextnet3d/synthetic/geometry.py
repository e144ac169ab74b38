"""Surface samplers for synthetic scenes: rectangles, boxes and cylinders sampled
at a given density (points per square metre), and rigid placement about z.

Every sampler draws its point count from a Poisson law of ``area x density``, so
a surface's share of a scene follows its area, as a scanner's would.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def rectangle(
    rng: np.random.Generator, origin: npt.ArrayLike, u: npt.ArrayLike, v: npt.ArrayLike, density: float
) -> Array:
    """Points uniform on the parallelogram ``origin + a u + b v``, a, b in [0, 1].

    Args:
        rng: the random stream.
        origin: a corner, (3,).
        u, v: the two edge vectors from that corner, (3,) each.
        density: expected points per square metre.
    """
    origin, u, v = (np.asarray(x, dtype=np.float64) for x in (origin, u, v))
    area = float(np.linalg.norm(np.cross(u, v)))
    n = int(rng.poisson(area * density))
    ab = rng.random((n, 2))
    return origin + ab[:, :1] * u + ab[:, 1:] * v


def box(
    rng: np.random.Generator, low: npt.ArrayLike, high: npt.ArrayLike, density: float, *, bottom: bool = True
) -> Array:
    """Points on the surface of the axis-aligned box [low, high].

    Args:
        bottom: include the bottom face (off for boxes standing on the floor,
            whose bottom a scanner never sees).
    """
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    size = high - low
    ex, ey, ez = np.diag(size)
    faces = [
        (low, ey, ez), (low + ex, ey, ez),  # x faces
        (low, ex, ez), (low + ey, ex, ez),  # y faces
        (low + ez, ex, ey),  # top
    ]  # fmt: skip
    if bottom:
        faces.append((low, ex, ey))
    return np.concatenate([rectangle(rng, o, a, b, density) for o, a, b in faces])


def cylinder(
    rng: np.random.Generator, centre: npt.ArrayLike, radius: float, height: float, density: float
) -> Array:
    """Points on an upright cylinder's side and top; ``centre`` is its base centre."""
    centre = np.asarray(centre, dtype=np.float64)
    n_side = int(rng.poisson(2 * np.pi * radius * height * density))
    n_top = int(rng.poisson(np.pi * radius**2 * density))
    angle = rng.uniform(0, 2 * np.pi, n_side)
    side = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), rng.uniform(0, height, n_side)])
    r = radius * np.sqrt(rng.random(n_top))
    angle = rng.uniform(0, 2 * np.pi, n_top)
    top = np.column_stack([r * np.cos(angle), r * np.sin(angle), np.full(n_top, height)])
    return centre + np.concatenate([side, top])


def place(points: Array, yaw: float, at: npt.ArrayLike) -> Array:
    """Rotates local points by ``yaw`` about z, then moves the origin to ``at``."""
    c, s = np.cos(yaw), np.sin(yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return points @ rotation.T + np.asarray(at, dtype=np.float64)


def footprint(half_x: float, half_y: float, yaw: float, at: npt.ArrayLike) -> tuple[Array, Array]:
    """The axis-aligned xy bounds (low, high) of a rotated rectangle centred at ``at``."""
    c, s = abs(np.cos(yaw)), abs(np.sin(yaw))
    half = np.array([c * half_x + s * half_y, s * half_x + c * half_y])
    centre = np.asarray(at, dtype=np.float64)[:2]
    return centre - half, centre + half


def segment_hits_box(start: Array, ends: Array, low: Array, high: Array, margin: float) -> npt.NDArray[np.bool_]:
    """For each segment ``start -> ends[i]``: does it pass through the box before
    the last ``margin`` metres (a point on the box's near face is not hidden by it,
    one on its far face is)?

    Args:
        start: (3,), e.g. the scanner.
        ends: (N, 3).
        low, high: the box's corners, (3,) each.
        margin: metres before the end point that do not count.
    """
    d = ends - start
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (low - start) / d
        t1 = (high - start) / d
    # A zero component: the segment is inside the slab (all t) or outside it (none).
    inside = (start >= low) & (start <= high)
    t_near = np.where(d == 0, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
    t_far = np.where(d == 0, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
    enter = t_near.max(axis=1)
    leave = t_far.min(axis=1)
    length = np.linalg.norm(d, axis=1)
    return (enter < leave) & (leave > 0) & (enter < 1.0 - margin / np.maximum(length, 1e-9))
