"""The block grid's cost on sparse and fine grids, and the random-block
sampler's per-call saving (issue 11 items 4, 5; issue 8's persistent cell
index), on the same machine in the same run.

- fine grid: room_blocks on N points with block_size = stride = STEP (the
  bounding box has (extent / STEP)^2 cells, the points occupy about N);
  each run in a fresh process, timed, with its peak RSS;
- kilometre scan: two 500-point rooms 1 km apart, 1 m blocks;
- random blocks: RandomBlockSampler.draw against random_blocks per call on a
  1 M-point room (the sampler builds its cell index once).

    python benchmarks/s3dis_grid_cost.py [--python PYTHON] [--points 500] [--steps 1e-3,3e-4,1e-4]

``--python`` runs the fine-grid cases under another interpreter too (e.g. one
whose contextnet3d is the code before the change), for a before/after ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]
from _timing import best_time, machine  # noqa: E402

from contextnet3d.s3dis import RandomBlockSampler, Room, random_blocks  # noqa: E402

CASE = textwrap.dedent(
    """
    import json, resource, sys, time
    import numpy as np
    from contextnet3d.s3dis import Room, room_blocks
    points, step, spread = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    rng = np.random.default_rng(0)
    xyz = np.zeros((points, 3), np.float32)
    xyz[:, 0] = rng.uniform(0, 6.5, points)
    xyz[:, 1] = rng.uniform(0, 4.0, points)
    if spread:  # a second copy of the room `spread` metres away in x and y
        xyz = np.concatenate([xyz, xyz + np.float32([spread, spread, 0])])
    n = len(xyz)
    room = Room(area="A", name="r", xyz=xyz, offset=np.zeros(3), rgb=np.zeros((n, 3), np.uint8), label=np.zeros(n, np.uint8))
    start = time.perf_counter()
    blocks = room_blocks(room, block_size=step, stride=step, num_point=8, min_points=1)
    seconds = time.perf_counter() - start
    import contextnet3d
    print(json.dumps({"package": contextnet3d.__file__, "seconds": seconds, "blocks": len(blocks), "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
    """
)


def run_case(python: str, points: int, step: float, spread: float, timeout: float) -> dict[str, float] | str:
    # This checkout's package for this interpreter, the other's own otherwise.
    env = dict(os.environ)
    if python == sys.executable:
        env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
    else:
        env.pop("PYTHONPATH", None)
    try:
        done = subprocess.run([python, "-c", CASE, str(points), str(step), str(spread)], capture_output=True, text=True, timeout=timeout, cwd="/", env=env)
    except subprocess.TimeoutExpired:
        return f"> {timeout:.0f} s (stopped)"
    if done.returncode != 0:
        last = done.stderr.strip().splitlines()[-1:] or [f"exit status {done.returncode}"]
        return "failed: " + last[0]
    return json.loads(done.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", action="append", default=[], help="another interpreter to run the fine-grid cases under")
    parser.add_argument("--points", type=int, default=500)
    parser.add_argument("--steps", default="1e-2,1e-3,3e-4,1e-4")
    parser.add_argument("--other-steps", default="1e-2,1e-3,3e-4", help="the steps run under --python (the old grid needs GBs at 1e-4)")
    parser.add_argument("--timeout", type=float, default=120.0)
    parser.add_argument("--room-points", type=int, default=1_000_000)
    args = parser.parse_args()
    print(machine())
    pythons = [sys.executable, *args.python]
    print(f"\nroom_blocks, {args.points} points over 6.5 x 4 m, block = stride (fresh process each)")
    steps = sorted({float(s) for s in args.steps.split(",")} | {float(s) for s in args.other_steps.split(",")}, reverse=True)
    for step in steps:
        for python in pythons:
            if (python == sys.executable) != (step in {float(s) for s in args.steps.split(",")}) and python == sys.executable:
                continue
            if python != sys.executable and step not in {float(s) for s in args.other_steps.split(",")}:
                continue
            print(f"  step {step:g} m, {python}: {run_case(python, args.points, step, 0.0, args.timeout)}")
    print(f"\nroom_blocks, two {args.points}-point rooms 1 km apart, 1 m blocks")
    for python in pythons:
        print(f"  {python}: {run_case(python, args.points, 1.0, 1000.0, args.timeout)}")

    rng = np.random.default_rng(1)
    n = args.room_points
    xyz = (np.round(rng.uniform(0, 1, (n, 3)) * [12000, 9000, 3000]) / 1000).astype(np.float32)
    room = Room(area="A", name="r", xyz=xyz, offset=np.zeros(3), rgb=rng.integers(0, 256, (n, 3), dtype=np.uint8), label=rng.integers(0, 13, n, dtype=np.uint8))
    for count in (1, 16):
        sampler = RandomBlockSampler(room)
        seeds = iter(range(10**9))
        drawn = best_time(lambda: sampler.draw(count, next(seeds)), repeat=5)
        called = best_time(lambda: random_blocks(room, count, seed=next(seeds)), repeat=5)
        built = best_time(lambda: RandomBlockSampler(room), repeat=3, min_seconds=0.0)
        print(
            f"\nrandom blocks, {n} points, {count} block(s) of 4096 a call: random_blocks {called * 1e3:.1f} ms, "
            f"RandomBlockSampler.draw {drawn * 1e3:.1f} ms ({called / drawn:.1f}x), constructor {built * 1e3:.1f} ms once"
        )


if __name__ == "__main__":
    main()
