"""The uniform rooms of the speed benchmarks and the block-edge tests: exactly
the points asked for, on their lattice, and read back by the S3DIS parser as
the same float64 values."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contextnet3d.s3dis import CLASSES, load_room
from contextnet3d.synthetic import uniform_room, write_uniform_room


def test_a_uniform_room_holds_the_points_asked_for_on_its_lattice() -> None:
    room = uniform_room(5000, size=(4.2, 3.0, 2.0), lattice=0.01, seed=3)
    assert len(room) == 5000 and room.xy64 is not None
    # Each value is the float64 nearest k / 100, what a parser reads for "k cm".
    np.testing.assert_array_equal(room.xy64, np.round(room.xy64 * 100) / 100)
    assert (room.xy64 >= 0).all() and (room.xy64.max(axis=0) < [4.2, 3.0]).all()
    np.testing.assert_array_equal(room.xyz[:, :2], room.xy64.astype(np.float32))
    assert set(np.unique(room.label)) <= set(range(len(CLASSES)))
    assert np.array_equal(uniform_room(5000, seed=3).xyz, uniform_room(5000, seed=3).xyz)


def test_a_written_uniform_room_parses_back_to_its_points(tmp_path: Path) -> None:
    folder = tmp_path / "Area_1" / "room_1"
    written = write_uniform_room(folder, 3000, size=(5.0, 4.0, 3.0), origin=(-20.5, 36.8, 0.07), seed=2)
    assert written == sum(f.stat().st_size for f in (folder / "Annotations").iterdir())
    parsed = load_room(folder)
    room = uniform_room(3000, size=(5.0, 4.0, 3.0), seed=2)
    assert len(parsed) == 3000
    # One file per class (read in the parser's file order): the same labelled
    # points, shifted by the origin, compared as sorted rows.
    def rows(label: np.ndarray, xy: np.ndarray) -> np.ndarray:
        table = np.column_stack([label, np.round(xy * 1000)])
        return table[np.lexsort(table.T[::-1])]

    np.testing.assert_array_equal(
        rows(parsed.label, parsed.xy64 + parsed.offset[:2]), rows(room.label, room.xy64 + [-20.5, 36.8])
    )
