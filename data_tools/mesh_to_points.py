"""Sample OFF meshes to point files in the layout of modelnet40_normal_resampled.

    python data_tools/mesh_to_points.py MESH_DIR OUT_DIR [--points 10000] [--seed 0]

Every ``*.off`` under MESH_DIR becomes ``OUT_DIR/<same relative path>.txt`` with
one ``x,y,z,nx,ny,nz`` line per point (area-weighted surface samples and their
face normals, from ``contextnet3d.sample_surface``). Files already written are
skipped, so an interrupted run resumes; each file is written under a temporary
name and renamed, so no half file is left behind. The meshes are only read.
"""

from __future__ import annotations

import argparse
import os
import sys
import zlib
from pathlib import Path

import numpy as np
from tqdm import tqdm

import contextnet3d as c3
from contextnet3d.io import read_off


def convert(mesh: Path, target: Path, points: int, seed: int) -> None:
    vertices, faces = read_off(mesh)
    # A per-file seed derived from its name: the same file gets the same
    # points whatever else is in the folder or the order of processing.
    file_seed = (seed << 32) ^ zlib.crc32(mesh.name.encode())
    xyz, normals, _ = c3.sample_surface(vertices, faces, points, seed=file_seed)
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(target.name + ".partial")
    np.savetxt(partial, np.hstack([xyz, normals]), fmt="%.6f", delimiter=",")
    os.replace(partial, target)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh_dir", type=Path)
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--points", type=int, default=10_000, help="points per mesh (default 10000)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    meshes = sorted(args.mesh_dir.rglob("*.off"))
    if not meshes:
        print(f"error: no .off files under {args.mesh_dir}", file=sys.stderr)
        return 2
    failed = 0
    for mesh in tqdm(meshes, unit="mesh"):
        target = args.out_dir / mesh.relative_to(args.mesh_dir).with_suffix(".txt")
        if target.exists():
            continue
        try:
            convert(mesh, target, args.points, args.seed)
        except ValueError as error:
            failed += 1
            tqdm.write(f"skipped {mesh}: {error}")
    print(f"{len(meshes) - failed} of {len(meshes)} meshes written to {args.out_dir}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
