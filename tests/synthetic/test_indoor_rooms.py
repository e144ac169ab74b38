"""The synthetic indoor rooms: S3DIS's raw layout, every class, overlapping
colours, local geometry that tells wall-set things from the wall, reproducible."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from contextnet3d.s3dis import CLASSES, load_room
from contextnet3d.synthetic import generate_room, write_synthetic_s3dis

#: S3DIS's line: x y z with millimetre decimals, then three integer colours.
LINE = re.compile(r"^-?\d+\.\d{3} -?\d+\.\d{3} -?\d+\.\d{3} \d{1,3} \d{1,3} \d{1,3}$")


@pytest.fixture(scope="module")
def area(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("synthetic")
    return write_synthetic_s3dis(root, areas=(3,), rooms_per_area=3, seed=5, density=150.0) / "Area_3"


def test_rooms_are_in_the_raw_layout(area: Path) -> None:
    rooms = sorted(p.name for p in area.iterdir())
    assert rooms == ["conferenceRoom_1", "lounge_1", "office_1"]
    for room in rooms:
        folder = area / room
        files = sorted((folder / "Annotations").iterdir())
        assert files and all(re.fullmatch(r"[a-z]+_\d+\.txt", f.name) for f in files)
        assert {f.name.split("_")[0] for f in files} <= set(CLASSES)
        lines = (folder / "Annotations" / files[0].name).read_text().splitlines()
        assert all(LINE.match(line) for line in lines[:200]), lines[:3]
        # The room-level file holds every annotated point once.
        total = sum(len(f.read_text().splitlines()) for f in files)
        assert len((folder / f"{room}.txt").read_text().splitlines()) == total


def test_rooms_parse_with_the_s3dis_reader_and_the_area_holds_every_class(area: Path) -> None:
    labels = []
    for folder in sorted(area.iterdir()):
        room = load_room(folder)
        assert not room.report, room.report[:3]  # nothing repaired or skipped
        labels.append(room.label)
    counts = np.bincount(np.concatenate(labels), minlength=len(CLASSES))
    shares = counts / counts.sum()
    assert (shares >= 0.005).all(), dict(zip(CLASSES, shares.round(4)))


def _colour_bins(rgb: np.ndarray) -> np.ndarray:
    q = rgb.astype(np.int64) // 32  # 8 levels a channel
    return q[:, 0] * 64 + q[:, 1] * 8 + q[:, 2]


def test_colour_alone_does_not_separate_the_classes(area: Path) -> None:
    rooms = [load_room(folder) for folder in sorted(area.iterdir())]
    rgb = np.concatenate([r.rgb for r in rooms])
    label = np.concatenate([r.label for r in rooms])
    # Per-class colour histograms over 512 bins, normalised.
    hist = np.zeros((len(CLASSES), 512))
    np.add.at(hist, (label, _colour_bins(rgb)), 1)
    per_class = hist / hist.sum(axis=1, keepdims=True)
    # Each class shares at least a fifth of its colour mass with some other class.
    overlap = np.minimum(per_class[:, None, :], per_class[None, :, :]).sum(axis=2)
    np.fill_diagonal(overlap, 0)
    assert (overlap.max(axis=1) >= 0.2).all(), dict(zip(CLASSES, overlap.max(axis=1).round(2)))
    # The best any colour-only rule can do (each bin to its most common class),
    # scored as the mean per-class recall, stays far from perfect.
    best_class = hist.argmax(axis=0)
    recall = np.array([hist[c, best_class == c].sum() / hist[c].sum() for c in range(len(CLASSES))])
    assert recall.mean() < 0.6, dict(zip(CLASSES, recall.round(2)))


def _wall_depth(xyz: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Signed distance into the room from the nearest wall plane (the floor's x-y extent)."""
    low, high = np.quantile(floor[:, :2], 0.0005, axis=0), np.quantile(floor[:, :2], 0.9995, axis=0)
    return np.min(np.hstack([xyz[:, :2] - low, high - xyz[:, :2]]), axis=1)


def test_doors_are_set_back_and_boards_stand_proud_of_the_wall() -> None:
    room = generate_room(np.random.default_rng(11), "office", density=200.0)
    xyz, label = room["xyz"], room["label"]
    depth = _wall_depth(xyz, xyz[label == CLASSES.index("floor")])
    wall = depth[label == CLASSES.index("wall")]
    door = depth[label == CLASSES.index("door")]
    board = depth[label == CLASSES.index("board")]
    window = depth[label == CLASSES.index("window")]
    assert abs(np.median(wall)) < 0.01
    assert np.median(door) < -0.02  # the slab is recessed
    assert np.median(window) < -0.05  # the glass sits deep in the wall
    assert 0.005 < np.median(board) < 0.05  # a thin panel, just proud


def test_the_same_seed_writes_the_same_bytes_and_another_seed_other_rooms(tmp_path: Path) -> None:
    def files(seed: int, name: str) -> dict[str, bytes]:
        root = write_synthetic_s3dis(tmp_path / name, areas=(1,), rooms_per_area=1, seed=seed, density=100.0)
        return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.txt"))}

    first, again, other = files(1, "a"), files(1, "b"), files(2, "c")
    assert first == again
    assert first != other


def test_an_unknown_room_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="room kind"):
        generate_room(np.random.default_rng(0), "kitchen")


@pytest.mark.parametrize(
    ("arguments", "message"),
    [({"areas": (7,)}, "areas must be"), ({"rooms_per_area": 0}, "rooms_per_area"), ({"density": 0.0}, "density")],
)
def test_bad_arguments_are_refused_before_anything_is_written(tmp_path: Path, arguments: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        write_synthetic_s3dis(tmp_path / "raw", **arguments)
    assert not (tmp_path / "raw").exists()
