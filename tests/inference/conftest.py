"""Fixtures of the inference tests: a real S3DIS room, seeded untrained
networks, and a tiny trained S3DIS run on synthetic rooms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from contextnet3d.inference import Predictor, SceneArrays
from contextnet3d.models import build_model
from contextnet3d.s3dis import CLASSES, Room, collect, load_room, prepare
from contextnet3d.synthetic import write_s3dis_tree
from contextnet3d.train import Trainer, load_config

ROOM = Path("s3dis") / "Stanford3dDataset_v1.2_Aligned_Version" / "Area_1" / "conferenceRoom_1"


@pytest.fixture(autouse=True)
def one_torch_thread():
    # Small networks on a shared 2-core machine: more threads only spin.
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def real_room(shared_data: Path) -> Room:
    path = shared_data / ROOM
    if not path.is_dir():
        pytest.skip(f"sample S3DIS room not found at {path}")
    return load_room(path)


def room_arrays(room: Room) -> tuple[SceneArrays, np.ndarray]:
    """The room as inference arrays built from its float64 coordinates, and those
    coordinates (what a tiled run streams)."""
    xyz64 = room.xyz.astype(np.float64) + room.offset
    xyz64[:, :2] = room.xy64 + room.offset[:2]
    shifted = xyz64 - xyz64.min(axis=0)
    arrays = SceneArrays(shifted.astype(np.float32), shifted[:, :2].copy(), room.rgb, room.label.astype(np.int64), "room")
    return arrays, xyz64


def seeded_predictor(channels: str = "pointnet9", num_point: int = 256, seed: int = 0) -> Predictor:
    torch.manual_seed(seed)
    model = build_model("tiny_semseg", num_classes=len(CLASSES), in_channels={"xyz": 3, "xyzrgb": 6, "pointnet9": 9}[channels])
    return Predictor.from_model(model, channels=channels, num_point=num_point, class_names=list(CLASSES))


class HeightProbe(nn.Module):
    """Logits that pick class ``round(z / step)`` (clipped) for every point: the
    label of a point is then a known function of the point itself, whatever
    block or pass saw it."""

    def __init__(self, classes: int, step: float) -> None:
        super().__init__()
        self.classes, self.step = classes, step

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        centres = torch.arange(self.classes, dtype=points.dtype) * self.step
        return -((points[..., 2:3] - centres) ** 2)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A tiny_semseg run trained a few steps on synthetic rooms (Area 2 held out);
    returns (data folder with rooms/, run folder)."""
    root = tmp_path_factory.mktemp("tiny_run")
    raw = write_s3dis_tree(root / "raw", areas=(1, 2), rooms_per_area=1, points_per_room=8000, seed=3)
    prepare(raw, root / "data", progress=False)
    collect(raw, root / "data" / "rooms", progress=False)
    config = load_config(
        "tiny_semseg",
        ["data.test_area=2", "data.num_points=256", "optim.batch_size=4", "data.workers=0", "run.max_steps=3"],
    )
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        Trainer(config, root / "data", root / "run", progress=False).fit()
    finally:
        torch.set_num_threads(before)
    return root / "data", root / "run"
