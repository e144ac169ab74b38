"""Fixtures of the training tests: small prepared datasets, made once per session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from contextnet3d.s3dis import prepare
from contextnet3d.synthetic import write_s3dis_tree

REPO = Path(__file__).resolve().parents[2]
S3DIS_RAW = REPO.parent / "shared" / "data" / "s3dis" / "Stanford3dDataset_v1.2_Aligned_Version"


@pytest.fixture(autouse=True)
def one_torch_thread():
    # Tiny networks on a shared 2-core machine: a second OpenMP thread only spins
    # against the other processes (steps measured 20x slower with two).
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def synthetic_s3dis(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Box-world rooms in two areas, prepared as 1 m blocks of 4096 points."""
    root = tmp_path_factory.mktemp("synthetic_s3dis")
    raw = write_s3dis_tree(root / "raw", areas=(1, 2), rooms_per_area=2, points_per_room=12_000, seed=3)
    prepare(raw, root / "blocks", progress=False)
    return root / "blocks"


@pytest.fixture(scope="session")
def same_room_twice(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real S3DIS room as Area_1 and again as Area_2: training on one and
    validating on the other scores the network on the very blocks it fitted."""
    room = S3DIS_RAW / "Area_1" / "conferenceRoom_1"
    if not room.is_dir():
        pytest.skip(f"sample S3DIS room not found at {room} (../shared/data beside the repository)")
    root = tmp_path_factory.mktemp("same_room_twice")
    for area in ("Area_1", "Area_2"):
        (root / "raw" / area).mkdir(parents=True)
        os.symlink(room, root / "raw" / area / "conferenceRoom_1")
    prepare(root / "raw", root / "blocks", progress=False)
    return root / "blocks"


def subprocess_env() -> dict[str, str]:
    """The environment of a training subprocess: one thread, this checkout first."""
    env = dict(os.environ, OMP_NUM_THREADS="1", CONTEXTNET3D_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env
