"""Sample OFF meshes to point files in the layout of modelnet40_normal_resampled.

    python data_tools/mesh_to_points.py MESH_DIR OUT_DIR [--points 10000] [--seed 0]

Every ``<class>_NNNN.off`` under MESH_DIR (ModelNet40's own tree,
``<class>/{train,test}/<class>_NNNN.off``, or any other) becomes
``OUT_DIR/<class>/<class>_NNNN.txt`` with one ``x,y,z,nx,ny,nz`` line per point
(area-weighted surface samples and their face normals, from
``contextnet3d.sample_surface``), the layout loaders of
modelnet40_normal_resampled read. Meshes under a ``train`` or ``test`` folder are
listed by id in ``OUT_DIR/modelnet40_train.txt`` / ``modelnet40_test.txt``.

Files already written are kept, so an interrupted run resumes; every file is
written under a temporary name and renamed, so no half file is left behind. The
meshes are only read.
"""

from __future__ import annotations

import argparse
import re
import sys
import zlib
from pathlib import Path

import numpy as np
from tqdm import tqdm

import contextnet3d as c3
from contextnet3d.io import read_off, write_atomically

#: ``<class>_NNNN``: the class is the id without its trailing number.
_ID = re.compile(r"^(?P<cls>.+)_(?P<number>\d+)$")
SPLITS = ("train", "test")


def shape_class(mesh: Path) -> str:
    """The class of a mesh: its file name without the trailing ``_NNNN``, else
    its folder (``train`` / ``test`` folders skipped)."""
    match = _ID.match(mesh.stem)
    if match:
        return match["cls"]
    folders = [p for p in mesh.parent.parts if p not in SPLITS]
    return folders[-1] if folders else mesh.stem


def convert(mesh: Path, target: Path, points: int, seed: int) -> None:
    vertices, faces = read_off(mesh)
    # A per-file seed derived from its name: the same file gets the same
    # points whatever else is in the folder or the order of processing.
    file_seed = (seed << 32) ^ zlib.crc32(mesh.name.encode())
    xyz, normals, _ = c3.sample_surface(vertices, faces, points, seed=file_seed)
    target.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(target, lambda path: np.savetxt(path, np.hstack([xyz, normals]), fmt="%.6f", delimiter=","))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh_dir", type=Path, help="folder of .off meshes (searched recursively)")
    parser.add_argument("out_dir", type=Path, help="output folder: <class>/<class>_NNNN.txt")
    parser.add_argument("--points", type=int, default=10_000, help="points per mesh (default 10000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampling (default 0)")
    args = parser.parse_args(argv)
    meshes = sorted(args.mesh_dir.rglob("*.off"))
    if not meshes:
        print(f"error: no .off files under {args.mesh_dir}", file=sys.stderr)
        return 2
    targets: dict[Path, Path] = {}
    for mesh in meshes:
        target = args.out_dir / shape_class(mesh) / f"{mesh.stem}.txt"
        if target in targets:
            print(f"error: {mesh} and {targets[target]} would both become {target}; rename one", file=sys.stderr)
            return 2
        targets[target] = mesh
    written = kept = 0
    failed: list[str] = []
    for target, mesh in tqdm(targets.items(), unit="mesh"):
        if target.exists():
            kept += 1
            continue
        try:
            convert(mesh, target, args.points, args.seed)
            written += 1
        except ValueError as error:
            failed.append(str(mesh))
            tqdm.write(f"skipped {mesh}: {error}")
    # The split lists come from the whole input tree, so a rerun rewrites them the same.
    for split in SPLITS:
        ids = sorted(mesh.stem for mesh in meshes if split in mesh.relative_to(args.mesh_dir).parts[:-1])
        if ids:
            write_atomically(args.out_dir / f"modelnet40_{split}.txt", lambda path: path.write_text("".join(f"{i}\n" for i in ids)))
    print(
        f"{args.out_dir}: {written} meshes written, {kept} already done, {len(failed)} failed"
        f" (of {len(meshes)})"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
