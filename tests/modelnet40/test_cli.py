"""``contextnet3d prepare modelnet40``: exit codes (0 done, 1 data errors,
2 bad arguments, 3 I/O) and the one-line summary."""

from __future__ import annotations

import numpy as np
import pytest

from contextnet3d.cli import main

from .test_prepare_meshes import write_cube


def test_a_run_and_its_rerun_print_one_line_each(small_resampled, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["prepare", "modelnet40", str(small_resampled), str(out), "--points", "20", "-q"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed == [f"modelnet40 (resampled): 3 train + 2 test shapes of 20 points, 3 classes: written to {out}"]
    assert main(["prepare", "modelnet40", str(small_resampled), str(out), "--points", "20", "-q"]) == 0
    assert capsys.readouterr().out.strip().endswith("nothing to do")
    assert np.load(out / "train_points.npy").shape == (3, 20, 6)


def test_from_meshes_samples_the_requested_points(tmp_path, capsys):
    write_cube(tmp_path / "ModelNet40" / "box" / "train" / "box_0001.off")
    out = tmp_path / "out"
    assert main(["prepare", "modelnet40", str(tmp_path / "ModelNet40"), str(out), "--from-meshes", "--points", "30", "-q"]) == 0
    assert "modelnet40 (meshes): 1 train + 0 test shapes of 30 points" in capsys.readouterr().out
    assert np.load(out / "train_points.npy").shape == (1, 30, 6)
    assert np.load(out / "test_points.npy").shape == (0, 30, 6)


def test_data_errors_exit_1_with_the_message(small_resampled, tmp_path, capsys):
    (small_resampled / "chair" / "chair_0001.txt").write_text("1,2\n")
    assert main(["prepare", "modelnet40", str(small_resampled), str(tmp_path / "out"), "--points", "20", "-q"]) == 1
    assert "chair_0001.txt, line 1: expected 6 finite float32 numbers" in capsys.readouterr().err


def test_a_folder_of_no_known_layout_exits_2(tmp_path, capsys):
    assert main(["prepare", "modelnet40", str(tmp_path), str(tmp_path / "out"), "-q"]) == 2
    assert "holds none of the ModelNet40 layouts" in capsys.readouterr().err


def test_bad_options_exit_2(small_resampled, tmp_path):
    with pytest.raises(SystemExit) as caught:
        main(["prepare", "modelnet40", str(small_resampled), str(tmp_path / "out"), "--points", "0"])
    assert caught.value.code == 2


def test_a_missing_folder_exits_3(tmp_path, capsys):
    assert main(["prepare", "modelnet40", str(tmp_path / "absent"), str(tmp_path / "out"), "-q"]) == 3
    assert "no such folder" in capsys.readouterr().err
