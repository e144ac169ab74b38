"""Speed of the native kernels against baselines measured in the same run.

    python benchmarks/native_kernels.py [--quick]

kd_order is timed against (a) the fastest plain-numpy ordering we could write
(kd_order_baselines.numpy_kd_order, same result) and (b) building scipy's
cKDTree on the same clouds. resample, sample_surface and farthest_point_sample
are timed against straightforward numpy versions. Printed as ratios, since the
machine is shared and absolute times drift.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

# Run from a checkout: its package (and built extension) first, then the helpers.
sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]

import contextnet3d as c3  # noqa: E402
from _timing import best_time, machine  # noqa: E402
from kd_order_baselines import ckdtree_build, numpy_kd_order  # noqa: E402

from contextnet3d.io import read_off  # noqa: E402

MESH = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "modelnet40" / "off" / "airplane_0001.off"


def bench_kd_order(repeat: int) -> None:
    rng = np.random.default_rng(0)
    print("\n## kd_order (ms per cloud; ratio = baseline time / native time)")
    print(f"{'batch':>10} {'native':>9} {'numpy':>9} {'cKDTree':>9} {'x numpy':>8} {'x cKDTree':>9}")
    for batch, n in [(16, 4096), (32, 1024)]:
        points = rng.random((batch, n, 3), dtype=np.float32)
        assert np.array_equal(c3.kd_order(points), numpy_kd_order(points)), "baseline disagrees"
        native = best_time(lambda: c3.kd_order(points), repeat=repeat)
        numpy_t = best_time(lambda: numpy_kd_order(points), repeat=repeat)
        ckd = best_time(lambda: ckdtree_build(points), repeat=repeat)
        per = 1e3 / batch
        print(
            f"{batch:>4}x{n:<5} {native * per:9.4f} {numpy_t * per:9.3f} {ckd * per:9.3f} "
            f"{numpy_t / native:8.1f} {ckd / native:9.1f}"
        )
    threads = c3.num_threads()
    c3.set_num_threads(1)
    points = rng.random((16, 4096, 3), dtype=np.float32)
    single = best_time(lambda: c3.kd_order(points), repeat=repeat)
    c3.set_num_threads(threads)
    print(f"one thread, 16x4096: {single * 1e3 / 16:.4f} ms per cloud ({threads} threads above)")


def numpy_sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator):
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    face = np.minimum(np.searchsorted(np.cumsum(area), rng.random(n) * area.sum(), side="right"), len(faces) - 1)
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    points = a[face] + u[:, None] * (b - a)[face] + w[:, None] * (c - a)[face]
    normals = cross[face] / area[face, None]
    return points.astype(np.float32), normals.astype(np.float32), face


def numpy_fps(points: np.ndarray, n: int) -> np.ndarray:
    picked = np.zeros(n, dtype=np.int64)
    nearest = np.full(len(points), np.inf, dtype=np.float32)
    for k in range(1, n):
        d = points - points[picked[k - 1]]
        nearest = np.minimum(nearest, np.einsum("ij,ij->i", d, d))
        picked[k] = np.argmax(nearest)
    return picked


def bench_sampling(repeat: int) -> None:
    rng = np.random.default_rng(1)
    print("\n## sampling (ratio = numpy time / native time)")
    for n, num_point in [(1_000_000, 4096), (100_000, 4096), (1000, 4096)]:
        native = best_time(lambda: c3.resample(n, num_point, seed=0), repeat=repeat)
        base = best_time(lambda: rng.choice(n, num_point, replace=n < num_point), repeat=repeat)
        print(f"resample {n:>9} -> {num_point}: {native * 1e6:9.1f} us ({1 / native:10.0f} calls/s), x{base / native:.1f} numpy choice")
    if MESH.is_file():
        vertices, faces = read_off(MESH)
        native = best_time(lambda: c3.sample_surface(vertices, faces, 1_000_000, seed=0), repeat=repeat)
        base = best_time(lambda: numpy_sample_surface(vertices, faces, 1_000_000, rng), repeat=max(2, repeat // 3))
        print(
            f"sample_surface 1M on {MESH.name} ({len(faces)} faces): {native * 1e3:.1f} ms "
            f"({1e6 / native / 1e6:.1f} M samples/s), x{base / native:.1f} numpy"
        )
    else:
        print(f"sample_surface: skipped, {MESH} not found")
    cloud = rng.random((4096, 3), dtype=np.float32)
    native = best_time(lambda: c3.farthest_point_sample(cloud, 1024), repeat=repeat)
    base = best_time(lambda: numpy_fps(cloud, 1024), repeat=max(2, repeat // 3))
    print(f"farthest_point_sample 4096 -> 1024: {native * 1e3:.2f} ms, x{base / native:.1f} numpy")
    batch = rng.random((16, 4096, 3), dtype=np.float32)
    native = best_time(lambda: c3.farthest_point_sample(batch, 1024), repeat=repeat)
    print(f"farthest_point_sample 16 x (4096 -> 1024): {native * 1e3:.2f} ms ({native * 1e3 / 16:.2f} ms per cloud)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer rounds (noisier)")
    args = parser.parse_args()
    repeat = 3 if args.quick else 7
    print(f"machine: {machine()}; contextnet3d threads: {c3.num_threads()}")
    bench_kd_order(repeat)
    bench_sampling(repeat)


if __name__ == "__main__":
    main()
