"""Block splitting speed: contextnet3d.s3dis.room_blocks (one pass of
bucketing, Rust) against a vectorised numpy split that sorts once by x, and
against PointNet's per-block scan (every point tested for every block), on
the same room in the same run. All three must find the same blocks.
Then random training crops: contextnet3d.s3dis.random_blocks against the
per-crop numpy mask of PointNet++-style loaders, on the same centres.

    python benchmarks/s3dis_blocks.py [--points 1000000] [--stride 0.5]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

# Run from a checkout: its package (and built extension) first, then the helpers.
sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]
from _timing import machine  # noqa: E402
from s3dis_common import best_of  # noqa: E402

import contextnet3d  # noqa: E402
from contextnet3d.s3dis import Room, random_blocks, room_blocks  # noqa: E402
from contextnet3d.synthetic import uniform_room  # noqa: E402


def grid(points: np.ndarray, block_size: float, stride: float) -> tuple[int, int]:
    limit = points.max(axis=0)
    nx = max(1, int(np.ceil((limit[0] - block_size) / stride)) + 1)
    ny = max(1, int(np.ceil((limit[1] - block_size) / stride)) + 1)
    return nx, ny


def features_of(points: np.ndarray, rgb: np.ndarray, pick: np.ndarray, maxima: np.ndarray, block_size: float) -> np.ndarray:
    p = points[pick]
    out = np.empty((len(pick), 9), np.float32)
    out[:, 0] = p[:, 0] - (p[:, 0].min() + block_size / 2)
    out[:, 1] = p[:, 1] - (p[:, 1].min() + block_size / 2)
    out[:, 2] = p[:, 2]
    out[:, 3:6] = rgb[pick] / 255.0
    out[:, 6:9] = p / maxima
    return out


def pointnet_sample(rng: np.random.Generator, n: int, num_point: int) -> np.ndarray:
    """PointNet's sample_data, the rule room_blocks(sampling="pointnet") follows."""
    if n == num_point:
        return np.arange(n)
    if n > num_point:
        return rng.integers(0, n, num_point)
    return np.concatenate([np.arange(n), rng.integers(0, n, num_point - n)])


def numpy_sorted_split(room: Room, block_size: float, stride: float, num_point: int, min_points: int) -> tuple[np.ndarray, list[int]]:
    """Vectorised numpy: sort once by x; per grid column a searchsorted slice,
    then a y mask inside the slice; sampling and features vectorised per block."""
    rng = np.random.default_rng(0)
    points = room.xyz.astype(np.float64)
    # Block edges are decided on the float64 shifted x, y, as PointNet decides
    # them (its rooms are float64 throughout), not on the float32 copy.
    if room.xy64 is not None:
        points[:, :2] = room.xy64
    maxima = points.max(axis=0)
    nx, ny = grid(points, block_size, stride)
    order = np.argsort(points[:, 0], kind="stable")
    xs = points[order, 0]
    features, counts = [], []
    for i in range(nx):
        x0 = i * stride
        column = order[np.searchsorted(xs, x0, "left") : np.searchsorted(xs, x0 + block_size, "right")]
        ys = points[column, 1]
        for j in range(ny):
            y0 = j * stride
            members = column[(ys >= y0) & (ys <= y0 + block_size)]
            if len(members) < min_points:
                continue
            pick = members[pointnet_sample(rng, len(members), num_point)]
            features.append(features_of(points, room.rgb, pick, maxima, block_size))
            counts.append(len(members))
    return np.stack(features), counts


def pointnet_scan_split(room: Room, block_size: float, stride: float, num_point: int, min_points: int) -> tuple[np.ndarray, list[int]]:
    """PointNet's room2blocks: for every block, a mask over every point."""
    rng = np.random.default_rng(0)
    points = room.xyz.astype(np.float64)
    # Block edges are decided on the float64 shifted x, y, as PointNet decides
    # them (its rooms are float64 throughout), not on the float32 copy.
    if room.xy64 is not None:
        points[:, :2] = room.xy64
    maxima = points.max(axis=0)
    nx, ny = grid(points, block_size, stride)
    features, counts = [], []
    for i in range(nx):
        for j in range(ny):
            x0, y0 = i * stride, j * stride
            inside = (
                (points[:, 0] <= x0 + block_size) & (points[:, 0] >= x0)
                & (points[:, 1] <= y0 + block_size) & (points[:, 1] >= y0)
            )  # fmt: skip
            if inside.sum() < min_points:
                continue
            members = np.flatnonzero(inside)
            pick = members[pointnet_sample(rng, len(members), num_point)]
            features.append(features_of(points, room.rgb, pick, maxima, block_size))
            counts.append(len(members))
    return np.stack(features), counts


def numpy_crops(room: Room, origins: np.ndarray, block_size: float, num_point: int) -> tuple[list[np.ndarray], list[int]]:
    """Random crops as PointNet++-style S3DIS loaders cut them: a mask over
    every point for each crop (at the given origins), then sampling and the
    9 channels as for the grid. Returns the features and each crop's count."""
    rng = np.random.default_rng(0)
    # Random crops are cut on the float32 points (random origins, no grid).
    points = room.xyz.astype(np.float64)
    maxima = points.max(axis=0)
    out, counts = [], []
    for x0, y0 in origins:
        inside = (
            (points[:, 0] >= x0) & (points[:, 0] <= x0 + block_size)
            & (points[:, 1] >= y0) & (points[:, 1] <= y0 + block_size)
        )  # fmt: skip
        members = np.flatnonzero(inside)
        pick = members[rng.choice(len(members), num_point, replace=len(members) < num_point)]
        out.append(features_of(points, room.rgb, pick, maxima, block_size))
        counts.append(len(members))
    return out, counts


def compare_crops(room: Room, count: int, num_point: int, label: str) -> None:
    ours = random_blocks(room, count, num_point=num_point, seed=1)
    _, counts = numpy_crops(room, ours.origins, 1.0, num_point)
    assert counts == list(ours.counts), "random_blocks and the numpy mask disagree on the crops' points"
    t_ours = best_of(5, lambda: random_blocks(room, count, num_point=num_point, seed=1))
    t_numpy = best_of(3, lambda: numpy_crops(room, ours.origins, 1.0, num_point))
    print(f"\n{label}: {len(room):,} points, {count} random 1 m crops")
    print(f"  random_blocks             {count / t_ours:9.0f} blocks/s  {t_ours * 1e3:8.1f} ms")
    print(f"  numpy mask per crop       {count / t_numpy:9.0f} blocks/s  {t_numpy * 1e3:8.1f} ms"
          f"   -> random_blocks is {t_numpy / t_ours:.0f}x faster")  # fmt: skip


REAL = Path(__file__).resolve().parents[1].parent / "shared/data/s3dis/Stanford3dDataset_v1.2_Aligned_Version"


def compare(room: Room, params: dict[str, float | int], label: str) -> None:
    ours = room_blocks(room, sampling="pointnet", **params)  # type: ignore[arg-type]
    _, numpy_counts = numpy_sorted_split(room, **params)  # type: ignore[arg-type]
    _, scan_counts = pointnet_scan_split(room, **params)  # type: ignore[arg-type]
    assert list(ours.counts) == numpy_counts == scan_counts, "the three splits disagree"
    blocks = len(ours)
    t_ours = best_of(5, lambda: room_blocks(room, sampling="pointnet", **params))  # type: ignore[arg-type]
    threads = contextnet3d.num_threads()
    contextnet3d.set_num_threads(1)
    t_ours_1 = best_of(5, lambda: room_blocks(room, sampling="pointnet", **params))  # type: ignore[arg-type]
    contextnet3d.set_num_threads(threads)
    t_numpy = best_of(3, lambda: numpy_sorted_split(room, **params))  # type: ignore[arg-type]
    t_scan = best_of(1, lambda: pointnet_scan_split(room, **params))  # type: ignore[arg-type]
    print(f"\n{label}: {len(room):,} points, {blocks} blocks")
    print(f"  room_blocks ({threads} threads)   {blocks / t_ours:9.0f} blocks/s  {t_ours * 1e3:8.1f} ms")
    print(f"  room_blocks (1 thread)    {blocks / t_ours_1:9.0f} blocks/s  {t_ours_1 * 1e3:8.1f} ms")
    print(f"  numpy, sorted once by x   {blocks / t_numpy:9.0f} blocks/s  {t_numpy * 1e3:8.1f} ms"
          f"   -> room_blocks is {t_numpy / t_ours:.1f}x faster ({t_numpy / t_ours_1:.1f}x on 1 thread)")  # fmt: skip
    print(f"  PointNet per-block scan   {blocks / t_scan:9.0f} blocks/s  {t_scan * 1e3:8.1f} ms"
          f"   -> room_blocks is {t_scan / t_ours:.0f}x faster ({t_scan / t_ours_1:.0f}x on 1 thread)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--stride", type=float, default=0.5)
    parser.add_argument("--num-point", type=int, default=4096)
    args = parser.parse_args()
    params = {"block_size": 1.0, "stride": args.stride, "num_point": args.num_point, "min_points": 100}
    print(f"machine: {machine()}")
    print(f"block 1.0 m, stride {args.stride}, {args.num_point} points a block, PointNet sampling on all sides")
    compare(uniform_room(args.points, size=(12.0, 9.0, 3.0), name="synthetic_1"), params, "synthetic room, 12 x 9 m, points in random order")
    from contextnet3d.s3dis import load_room

    for real in sorted(REAL.glob("Area_*/*")):
        compare(load_room(real), params, f"real room {real.parent.name}/{real.name}")
    compare_crops(uniform_room(args.points, size=(12.0, 9.0, 3.0), name="synthetic_1"), 64, args.num_point, "synthetic room, 12 x 9 m")


if __name__ == "__main__":
    main()
