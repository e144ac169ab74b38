"""PointNet's HDF5 layout: export of prepared blocks and import back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contextnet3d.s3dis import PreparedBlocks, export_hdf5, import_hdf5, prepare

from .test_prepare import synthetic_tree

h5py = pytest.importorskip("h5py", reason="the hdf5 extra (h5py) is not installed")


def test_export_writes_pointnets_layout_and_import_reads_it_back(tmp_path: Path) -> None:
    raw = synthetic_tree(tmp_path / "raw", rooms=3)
    prepare(raw, tmp_path / "out", stride=0.5, num_point=4096, min_points=50, progress=False)
    blocks = PreparedBlocks(tmp_path / "out")
    paths = export_hdf5(tmp_path / "out", tmp_path / "h5", blocks_per_file=40)
    assert [p.name for p in paths] == [f"ply_data_all_{k}.h5" for k in range(-(-len(blocks) // 40))]
    with h5py.File(paths[0], "r") as f:
        assert f["data"].shape == (40, 4096, 9) and f["data"].dtype == np.float32
        assert f["label"].shape == (40, 4096) and f["label"].dtype == np.uint8
    rooms = (tmp_path / "h5" / "room_filelist.txt").read_text().splitlines()
    assert len(rooms) == len(blocks) and rooms[0] == "Area_1_office_1" and rooms[-1] == "Area_1_office_3"
    back = import_hdf5(tmp_path / "h5")
    assert back.rooms == rooms and len(back) == len(blocks)
    for i in (0, 41, len(blocks) - 1):
        np.testing.assert_array_equal(back.features[i], blocks[i][0])
        np.testing.assert_array_equal(back.labels[i], blocks[i][1])
    assert back.area_mask(1).all() and not back.area_mask(10).any()


def test_import_refuses_a_folder_without_blocks_or_room_list(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="ply_data_all"):
        import_hdf5(tmp_path)
    with h5py.File(tmp_path / "ply_data_all_0.h5", "w") as f:
        f["data"] = np.zeros((2, 8, 9), np.float32)
        f["label"] = np.zeros((2, 8), np.uint8)
    with pytest.raises(FileNotFoundError, match="room_filelist"):
        import_hdf5(tmp_path)
    (tmp_path / "room_filelist.txt").write_text("Area_1_a\n")
    with pytest.raises(ValueError, match="names 1 blocks but the .h5 files hold 2"):
        import_hdf5(tmp_path)
