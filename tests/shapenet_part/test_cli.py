"""``contextnet3d prepare shapenet-part``: exit codes (0 done, 1 data errors,
3 I/O) and the one-line summary."""

from __future__ import annotations

from contextnet3d.cli import main

from .conftest import SYNSETS


def test_a_run_and_its_rerun_print_one_line_each(small_tree, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["prepare", "shapenet-part", str(small_tree), str(out), "-q"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed == [f"shapenet-part: 3 train + 1 val + 2 test shapes, 98 points: written to {out}"]
    assert main(["prepare", "shapenet-part", str(small_tree), str(out), "-q"]) == 0
    assert capsys.readouterr().out.strip().endswith("nothing to do")


def test_a_part_outside_its_category_exits_1(small_tree, tmp_path, capsys):
    (small_tree / SYNSETS["Table"] / "t1.txt").write_text("0 0 0 0 0 1 47\n0 0 0 0 0 1 3\n")
    assert main(["prepare", "shapenet-part", str(small_tree), str(tmp_path / "out"), "-q"]) == 1
    assert "t1.txt, line 2: part 3 is not one of Table's parts (47-49)" in capsys.readouterr().err


def test_a_missing_folder_exits_3(tmp_path, capsys):
    assert main(["prepare", "shapenet-part", str(tmp_path / "absent"), str(tmp_path / "out"), "-q"]) == 3
    assert "no such folder" in capsys.readouterr().err
