"""sample_surface: area-weighted faces, uniform points on a face, face normals."""

from __future__ import annotations

import numpy as np
import pytest

import contextnet3d as c3
from contextnet3d.io import read_off


def barycentric(points, a, b, c):
    """(u, w) with p = a + u (b - a) + w (c - a), by least squares per point."""
    ab, ac, ap = b - a, c - a, points - a
    d00, d01, d11 = (ab * ab).sum(1), (ab * ac).sum(1), (ac * ac).sum(1)
    d20, d21 = (ap * ab).sum(1), (ap * ac).sum(1)
    denom = d00 * d11 - d01 * d01
    return (d11 * d20 - d01 * d21) / denom, (d00 * d21 - d01 * d20) / denom


@pytest.fixture(scope="module")
def airplane(shared_data):
    return read_off(shared_data / "modelnet40" / "off" / "airplane_0001.off")


def test_samples_lie_on_their_face_of_a_real_mesh(airplane):
    vertices, faces = airplane
    points, normals, face = c3.sample_surface(vertices, faces, 20_000, seed=0)
    assert points.shape == (20_000, 3) and points.dtype == np.float32
    assert normals.dtype == np.float32 and face.dtype == np.int64
    a, b, c = (vertices[faces[face, k]] for k in range(3))
    u, w = barycentric(points.astype(np.float64), a, b, c)
    scale = np.abs(vertices).max()
    # Off-plane residual and barycentric range, up to float32 rounding.
    residual = points - (a + u[:, None] * (b - a) + w[:, None] * (c - a))
    assert np.abs(residual).max() < 1e-5 * scale
    tolerance = 1e-3
    assert (u > -tolerance).all() and (w > -tolerance).all() and (u + w < 1 + tolerance).all()


def test_normals_are_the_unit_face_normals(airplane):
    vertices, faces = airplane
    _, normals, face = c3.sample_surface(vertices, faces, 5_000, seed=1)
    a, b, c = (vertices[faces[face, k]] for k in range(3))
    expected = np.cross(b - a, c - a)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(normals, expected, atol=1e-6)


def test_faces_are_chosen_in_proportion_to_their_area(airplane):
    vertices, faces = airplane
    n = 400_000
    _, _, face = c3.sample_surface(vertices, faces, n, seed=2)
    area = 0.5 * np.linalg.norm(
        np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]),
        axis=1,
    )
    # Group faces into 20 bins of equal total area (by sorted cumulative
    # area): each bin should receive 1/20 of the samples.
    order = np.argsort(area)
    bins = np.minimum((np.cumsum(area[order]) / area.sum() * 20).astype(int), 19)
    face_bin = np.empty(len(faces), dtype=int)
    face_bin[order] = bins
    share = np.bincount(face_bin[face], minlength=20) / n
    expected = np.bincount(bins, weights=area[order], minlength=20) / area.sum()
    np.testing.assert_allclose(share, expected, atol=0.004)
    assert (np.bincount(face, minlength=len(faces))[area == 0] == 0).all()


def test_points_are_uniform_within_a_triangle():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float64)
    points, normals, _ = c3.sample_surface(vertices, [[0, 1, 2]], 200_000, seed=3)
    np.testing.assert_array_equal(normals, np.tile([0, 0, 1], (200_000, 1)))
    # Uniform on the triangle x, y >= 0, x + y <= 1: E[x] = E[y] = 1/3 and
    # the quarter-area sub-triangle x + y <= 1/2 holds a quarter of the points.
    assert (points[:, 0] >= 0).all() and (points[:, 1] >= 0).all()
    assert (points[:, 0] + points[:, 1] <= 1 + 1e-6).all()
    np.testing.assert_allclose(points[:, :2].mean(0), [1 / 3, 1 / 3], atol=3e-3)
    assert abs((points[:, 0] + points[:, 1] <= 0.5).mean() - 0.25) < 3e-3


def test_same_seed_same_samples_whatever_the_thread_count(airplane):
    vertices, faces = airplane
    before = c3.num_threads()
    try:
        c3.set_num_threads(1)
        one = c3.sample_surface(vertices, faces, 70_000, seed=9)
        c3.set_num_threads(2)
        two = c3.sample_surface(vertices, faces, 70_000, seed=9)
    finally:
        c3.set_num_threads(before)
    for x, y in zip(one, two):
        np.testing.assert_array_equal(x, y)


SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)


@pytest.mark.parametrize(
    ("vertices", "faces", "error", "message"),
    [
        (SQUARE, [[0, 1, 4]], ValueError, r"faces\[0, 2\] = 4 is not a vertex index.*4 vertices"),
        (SQUARE, [[0, -1, 2]], ValueError, r"faces\[0, 1\] = -1"),
        (SQUARE, np.zeros((0, 3), np.int64), ValueError, r"no faces"),
        (SQUARE, [[0, 1]], ValueError, r"faces must have shape \(F, 3\)"),
        (SQUARE[:, :2], [[0, 1, 2]], ValueError, r"vertices must have shape \(V, 3\)"),
        (SQUARE, [[0, 0, 1]], ValueError, r"total area is 0"),
        (SQUARE, [[0.0, 1.0, 2.0]], TypeError, r"faces must have dtype an integer dtype, got"),
        (np.where(SQUARE == 1, np.nan, SQUARE), [[0, 1, 2]], ValueError, r"vertices\[1, 0\] is NaN"),
    ],
)
def test_bad_meshes_are_refused_with_the_reason(vertices, faces, error, message):
    with pytest.raises(error, match=message):
        c3.sample_surface(vertices, faces, 10, seed=0)


@pytest.mark.parametrize("n", [2**40, 2**62, 2**64 - 1])
def test_a_sample_count_beyond_the_machine_is_a_memory_error_not_an_abort(n):
    with pytest.raises(MemoryError, match=rf"sample_surface: n = {n} samples .* need .* bytes\), more than"):
        c3.sample_surface(SQUARE, [[0, 1, 2]], n, seed=0)


@pytest.mark.parametrize("dtype", [np.uint64, np.uint32, np.uint16])
def test_unsigned_faces_work_and_a_too_large_index_is_reported_as_given(dtype):
    faces = np.array([[0, 1, 2], [0, 2, 3]], dtype=dtype)
    points, _, face_index = c3.sample_surface(SQUARE, faces, 100, seed=0)
    assert points.shape == (100, 3) and set(face_index.tolist()) <= {0, 1}
    if dtype is np.uint64:
        faces[1, 2] = 2**63
        with pytest.raises(ValueError, match=r"faces\[1, 2\] = 9223372036854775808 is not a vertex index.*4 vertices"):
            c3.sample_surface(SQUARE, faces, 10, seed=0)


@pytest.mark.parametrize(("n", "seed"), [(-1, 0), (10, -2)])
def test_negative_counts_and_seeds_are_a_value_error(n, seed):
    with pytest.raises(ValueError, match=r"(n|seed) must be a non-negative whole number"):
        c3.sample_surface(SQUARE, [[0, 1, 2]], n, seed=seed)
