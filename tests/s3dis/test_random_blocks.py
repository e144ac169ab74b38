"""random_blocks against a numpy reference of the block rule (closed square,
z unbounded) written from the reference doc: every block is centred on a
room point, holds exactly the points of its square, samples only from them,
and has the channels of room_blocks given its indices."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

import contextnet3d
from contextnet3d.s3dis import RandomBlockSampler, Room, load_room, random_blocks

from .conftest import reference_features, synthetic_room


def members_by_scan(xyz: np.ndarray, origin: np.ndarray, block_size: float) -> np.ndarray:
    points = xyz.astype(np.float64)
    x0, y0 = origin
    inside = (
        (points[:, 0] >= x0) & (points[:, 0] <= x0 + block_size)
        & (points[:, 1] >= y0) & (points[:, 1] <= y0 + block_size)
    )  # fmt: skip
    return np.flatnonzero(inside)


def check_blocks(room: Room, blocks, block_size: float, centred: bool) -> None:  # type: ignore[no-untyped-def]
    xy = room.xyz[:, :2].astype(np.float64)
    for b in range(len(blocks)):
        centre = blocks.origins[b] + block_size / 2
        assert (xy == centre).all(axis=1).any(), f"block {b} is not centred on a room point"
        members = members_by_scan(room.xyz, blocks.origins[b], block_size)
        assert blocks.counts[b] == len(members)
        idx = blocks.indices[b]
        assert np.isin(idx, members).all(), f"block {b} holds points from outside it"
        np.testing.assert_array_equal(blocks.labels[b], room.label[idx])
        np.testing.assert_array_equal(blocks.features[b], reference_features(room, idx, blocks.origins[b], block_size, centred))


@pytest.mark.parametrize("features", ["pointnet", "centered"])
def test_real_rooms_blocks_match_the_reference_rule_and_channels(real_room_dir: Path, features: str) -> None:
    room = load_room(real_room_dir)
    blocks = random_blocks(room, 12, features=features, sampling="pointnet", seed=4)  # type: ignore[arg-type]
    assert blocks.features.shape == (12, 4096, 9) and blocks.features.dtype == np.float32
    assert blocks.indices.dtype == np.int64 and blocks.origins.shape == (12, 2)
    assert (blocks.counts >= 100).all()
    check_blocks(room, blocks, 1.0, features == "centered")


@pytest.mark.parametrize("block_size", [0.5, 1.0, 1.7])
def test_points_on_block_edges_are_members(block_size: float) -> None:
    # A 1 cm lattice: many points lie exactly on a block's edges.
    room = synthetic_room(30_000, 7)
    blocks = random_blocks(room, 30, block_size=block_size, num_point=128, min_points=1, seed=1)
    check_blocks(room, blocks, block_size, False)


def test_no_replacement_draws_distinct_points_when_the_block_has_enough() -> None:
    room = synthetic_room(40_000, 2)
    blocks = random_blocks(room, 10, num_point=256)
    for b in range(len(blocks)):
        assert blocks.counts[b] >= 256
        assert len(np.unique(blocks.indices[b])) == 256


def test_seed_picks_the_crops_and_the_thread_count_does_not() -> None:
    room = synthetic_room(50_000, 3)
    threads = contextnet3d.num_threads()
    try:
        contextnet3d.set_num_threads(1)
        one = random_blocks(room, 16, seed=9)
        contextnet3d.set_num_threads(2)
        two = random_blocks(room, 16, seed=9)
    finally:
        contextnet3d.set_num_threads(threads)
    np.testing.assert_array_equal(one.origins, two.origins)
    np.testing.assert_array_equal(one.indices, two.indices)
    np.testing.assert_array_equal(one.features, two.features)
    other = random_blocks(room, 16, seed=10)
    assert not np.array_equal(one.origins, other.origins)
    # The draws spread over the room instead of repeating one place.
    assert len(np.unique(one.origins, axis=0)) == 16


def test_sparse_draws_are_redrawn_and_the_fullest_kept() -> None:
    # A dense 1 m patch in a sparse 20 m room: with min_points above what any
    # sparse block holds, redraws find the patch far more often than one draw.
    rng = np.random.default_rng(0)
    sparse = rng.uniform(0, 20, (2_000, 3))
    dense = rng.uniform(0, 1, (8_000, 3)) + [9.5, 9.5, 0]
    xyz = np.concatenate([sparse, dense]).astype(np.float32)
    room = Room(
        area="Area_0", name="patch_1", xyz=xyz, offset=np.zeros(3),
        rgb=np.zeros((len(xyz), 3), np.uint8), label=np.zeros(len(xyz), np.uint8),
    )  # fmt: skip
    once = random_blocks(room, 40, min_points=500, attempts=1, num_point=64)
    redrawn = random_blocks(room, 40, min_points=500, attempts=16, num_point=64)
    assert (redrawn.counts >= 500).mean() > 0.95 > (once.counts >= 500).mean()
    # Beyond the attempts the fullest draw is kept, not an error.
    kept = random_blocks(room, 5, min_points=10**9, attempts=3, num_point=64)
    assert len(kept) == 5 and (kept.counts > 0).all()


def test_zero_blocks_and_bad_arguments() -> None:
    room = synthetic_room(2_000, 4)
    empty = random_blocks(room, 0, num_point=32)
    assert empty.features.shape == (0, 32, 9) and empty.origins.shape == (0, 2)
    with pytest.raises(ValueError, match="attempts"):
        random_blocks(room, 1, attempts=0)
    with pytest.raises(ValueError, match="block_size"):
        random_blocks(room, 1, block_size=-1.0)
    with pytest.raises(ValueError, match="sampling"):
        random_blocks(room, 1, sampling="random")  # type: ignore[arg-type]
    with pytest.raises(OverflowError):
        random_blocks(room, -1)
    with pytest.raises(MemoryError, match=r"shape \(10000000000000, 4096, 9\)"):
        random_blocks(room, 10**13)
    broken = Room(area="A", name="r", xyz=room.xyz, offset=room.offset, rgb=room.rgb, label=room.label[:5])
    with pytest.raises(ValueError, match=r"label must have shape \(2000,\)"):
        random_blocks(broken, 1)
    xyz = room.xyz.copy()
    xyz[5, 2] = np.inf
    holed = Room(area="A", name="r", xyz=xyz, offset=room.offset, rgb=room.rgb, label=room.label)
    with pytest.raises(ValueError, match=r"non-finite value \(inf\) at index \[5, 2\]; drop or repair"):
        random_blocks(holed, 1)
    nowhere = Room(area="A", name="r", xyz=np.zeros((0, 3), np.float32), offset=np.zeros(3),
                   rgb=np.zeros((0, 3), np.uint8), label=np.zeros(0, np.uint8))  # fmt: skip
    with pytest.raises(ValueError, match="without points"):
        random_blocks(nowhere, 1)


def _same_blocks(a, b) -> None:  # type: ignore[no-untyped-def]
    for name in ("features", "labels", "indices", "origins", "counts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"block_size": 0.5, "num_point": 256, "min_points": 50, "sampling": "pointnet", "features": "centered", "attempts": 3},
    ],
)
def test_a_sampler_draws_exactly_what_random_blocks_draws(options: dict[str, object]) -> None:
    room = synthetic_room(30_000, 9)
    sampler = RandomBlockSampler(room, **options)  # type: ignore[arg-type]
    assert len(sampler) == len(room)
    for seed in (0, 1, 2**63 + 5):
        _same_blocks(sampler.draw(6, seed), random_blocks(room, 6, seed=seed, **options))  # type: ignore[arg-type]
    assert len(sampler.draw(0, 0)) == 0


def test_a_sampler_on_a_real_room_equals_random_blocks(real_room_dir: Path) -> None:
    room = load_room(real_room_dir)
    sampler = RandomBlockSampler(room, num_point=1024)
    _same_blocks(sampler.draw(10, 4), random_blocks(room, 10, num_point=1024, seed=4))


class _Crops(torch.utils.data.Dataset):  # type: ignore[type-arg]
    """Builds its sampler in the worker, on first use (it cannot be pickled)."""

    def __init__(self, room: Room) -> None:
        self.room = room
        self.sampler: RandomBlockSampler | None = None

    def __len__(self) -> int:
        return 4

    def __getitem__(self, epoch: int) -> np.ndarray:
        if self.sampler is None:
            self.sampler = RandomBlockSampler(self.room, num_point=128)
        return self.sampler.draw(3, epoch).indices


def test_a_sampler_built_in_dataloader_workers_gives_the_same_draws() -> None:
    room = synthetic_room(5_000, 10)
    # Drawn here first, so the workers fork from a process whose thread pool
    # is running (they must build their own, not wait on the parent's).
    want = [random_blocks(room, 3, num_point=128, seed=epoch).indices for epoch in range(4)]
    loader = torch.utils.data.DataLoader(_Crops(room), batch_size=None, num_workers=2)
    got = list(loader)
    assert len(got) == 4
    for epoch, indices in enumerate(got):
        np.testing.assert_array_equal(indices, want[epoch])
    with pytest.raises(TypeError, match="cannot be pickled; build it inside"):
        pickle.dumps(RandomBlockSampler(room))


def test_a_sampler_refuses_what_random_blocks_refuses() -> None:
    room = synthetic_room(1_000, 11)
    with pytest.raises(ValueError, match="attempts"):
        RandomBlockSampler(room, attempts=0)
    with pytest.raises(ValueError, match="sampling"):
        RandomBlockSampler(room, sampling="random")  # type: ignore[arg-type]
    empty = Room(area="A", name="r", xyz=np.zeros((0, 3), np.float32), offset=np.zeros(3), rgb=np.zeros((0, 3), np.uint8), label=np.zeros(0, np.uint8))
    with pytest.raises(ValueError, match="without points"):
        RandomBlockSampler(empty).draw(1, 0)
