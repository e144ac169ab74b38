"""load_room: the reader against the numpy reference on real rooms, and one
test per known fault of real copies and per kind of bad input."""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from contextnet3d import DataFormatError
from contextnet3d.s3dis import CLASSES, load_room

from .conftest import reference_load_room, write_room

GOOD = b"1.000 2.000 3.000 10 20 30\n4.500 5.500 6.500 40 50 60\n"


def test_real_rooms_match_the_reference_points_labels_and_shift(real_room_dir: Path) -> None:
    room = load_room(real_room_dir)
    want = reference_load_room(real_room_dir)
    assert room.area == real_room_dir.parent.name and room.name == real_room_dir.name
    np.testing.assert_array_equal(room.offset, want["offset"])
    np.testing.assert_array_equal(room.xyz, want["xyz"])
    np.testing.assert_array_equal(room.rgb, want["rgb"])
    np.testing.assert_array_equal(room.label, want["label"])
    assert room.xyz.dtype == np.float32 and room.rgb.dtype == np.uint8 and room.label.dtype == np.uint8
    assert room.xyz.min(axis=0).tolist() == [0.0, 0.0, 0.0]
    assert room.report == []


def test_files_are_read_in_name_order_and_stairs_is_clutter(tmp_path: Path) -> None:
    room_dir = write_room(
        tmp_path,
        {"wall_1.txt": b"0 0 0 1 1 1\n", "stairs_1.txt": b"1 1 1 2 2 2\n", "chair_2.txt": b"2 2 2 3 3 3\n"},
    )
    room = load_room(room_dir)
    # chair_2 < stairs_1 < wall_1
    assert room.label.tolist() == [CLASSES.index("chair"), CLASSES.index("clutter"), CLASSES.index("wall")]
    assert room.rgb[:, 0].tolist() == [3, 2, 1]
    assert (room.area, room.name) == ("Area_9", "office_1")


def test_raw_equals_xyz_plus_offset(tmp_path: Path) -> None:
    room = load_room(write_room(tmp_path, {"floor_1.txt": b"-15.609 39.505 2.214 71 64 54\n-15.000 40.000 3.000 1 2 3\n"}))
    np.testing.assert_array_equal(room.offset, [-15.609, 39.505, 2.214])
    np.testing.assert_allclose(room.xyz + room.offset, [[-15.609, 39.505, 2.214], [-15.0, 40.0, 3.0]], atol=1e-6)


# --- The known faults (reference doc table); raw files are never changed. ---


def test_control_byte_in_place_of_a_space_is_read_as_a_space(tmp_path: Path) -> None:
    data = GOOD + b"1.000 2.000\x033.000 7 8 9\n"
    room_dir = write_room(tmp_path, {"ceiling_1.txt": data})
    room = load_room(room_dir)
    assert len(room) == 3 and room.rgb[2].tolist() == [7, 8, 9]
    np.testing.assert_allclose(room.xyz[2] + room.offset, [1.0, 2.0, 3.0])
    [entry] = room.report
    assert entry.file.endswith("ceiling_1.txt") and entry.line == 3 and entry.action == "repaired"
    assert entry.text == "1.000 2.000\\x033.000 7 8 9" and "read as a space" in entry.detail
    assert (room_dir / "Annotations" / "ceiling_1.txt").read_bytes() == data


def test_control_byte_inside_a_number_is_deleted(tmp_path: Path) -> None:
    # Area_5/office_19 `103.0\x100000` and Area_3/hallway_2 `-9.1\x160` (-> -9.160).
    room = load_room(write_room(tmp_path, {"ceiling_1.txt": GOOD + b"1.0 -9.1\x1660 3.0 103.0\x100000 8 9\n"}))
    np.testing.assert_allclose(room.xyz[2] + room.offset, [1.0, -9.16, 3.0])
    assert room.rgb[2].tolist() == [103, 8, 9]
    assert [(e.line, e.action) for e in room.report] == [(3, "repaired")]
    assert "deleted" in room.report[0].detail


def test_rgb_written_as_floats_is_accepted_silently(tmp_path: Path) -> None:
    room = load_room(write_room(tmp_path, {"wall_1.txt": b"1.0 2.0 3.0 106.000000 7.000000 255.000000\n"}))
    assert room.rgb.tolist() == [[106, 7, 255]] and room.report == []


def test_crlf_trailing_spaces_blank_lines_and_nul_padding_are_fine(tmp_path: Path) -> None:
    data = b"1.0 2.0 3.0 1 2 3  \r\n\r\n4.0\t5.0 6.0 4 5 6\t\r\n\n\n\x00\x00\x00"
    room = load_room(write_room(tmp_path, {"wall_1.txt": data}))
    assert room.rgb.tolist() == [[1, 2, 3], [4, 5, 6]] and room.report == []


def test_nul_byte_beside_a_number_is_dropped_and_reported(tmp_path: Path) -> None:
    room = load_room(write_room(tmp_path, {"wall_1.txt": GOOD + b"7.0\x00 8.0 9.0 1 2 3\n"}))
    np.testing.assert_allclose(room.xyz[2] + room.offset, [7.0, 8.0, 9.0])
    assert [(e.line, e.action) for e in room.report] == [(3, "repaired")]


def test_a_line_with_no_valid_reading_is_an_error_naming_file_and_line(tmp_path: Path) -> None:
    room_dir = write_room(tmp_path, {"board_1.txt": GOOD + b"1.0 2.0 3.0 4 5\n" + GOOD})
    with pytest.raises(DataFormatError, match=r"board_1\.txt, line 3: expected 6 numbers") as info:
        load_room(room_dir)
    assert isinstance(info.value, ValueError)


def test_skip_drops_bad_lines_and_reports_them(tmp_path: Path) -> None:
    room_dir = write_room(tmp_path, {"board_1.txt": GOOD + b"1.0 2.0 3.0 4 5\n" + b"x 1 2 3 4 5\n" + GOOD})
    room = load_room(room_dir, on_bad_line="skip")
    assert len(room) == 4
    assert [(e.line, e.action) for e in room.report] == [(3, "skipped"), (4, "skipped")]
    assert room.report[1].text == "x 1 2 3 4 5" and "field 1 (x)" in room.report[1].detail


def test_ambiguous_control_bytes_are_not_guessed(tmp_path: Path) -> None:
    # Two readings give two different points: 1 2 3 4 56 7 and 1 2 34 5 6 7.
    room_dir = write_room(tmp_path, {"wall_1.txt": GOOD + b"1 2 3\x014 5\x016 7\n"})
    with pytest.raises(DataFormatError, match=r"line 3: ambiguous"):
        load_room(room_dir)


def test_line_numbers_are_right_in_files_parsed_in_parallel_chunks(tmp_path: Path) -> None:
    # Over 1 MiB, so the file is cut into chunks parsed on several threads.
    lines = [b"%d.000 1.000 2.000 1 2 3" % i for i in range(80_000)]
    lines[61_234] = b"1.000 2.000 3.000 1 2 3\x01"
    lines[70_001] = b"1.000 2.000\x043.000 1 2 3"
    room = load_room(write_room(tmp_path, {"wall_1.txt": b"\n".join(lines) + b"\n"}), on_bad_line="skip")
    assert [(e.line, e.action) for e in room.report] == [(61_235, "repaired"), (70_002, "repaired")]
    assert len(room) == 80_000


# --- Bad input. ---


def test_missing_annotations_folder_is_file_not_found(tmp_path: Path) -> None:
    (tmp_path / "Area_1" / "office_1").mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match="Annotations"):
        load_room(tmp_path / "Area_1" / "office_1")


def test_empty_file_is_an_error_or_skipped_and_reported(tmp_path: Path) -> None:
    room_dir = write_room(tmp_path, {"wall_1.txt": GOOD, "door_1.txt": b""})
    # A fault of the whole file: no line is named.
    with pytest.raises(DataFormatError, match=r"door_1\.txt: the file holds no points"):
        load_room(room_dir)
    room = load_room(room_dir, on_bad_line="skip")
    assert len(room) == 2 and [(e.line, e.action) for e in room.report] == [(0, "skipped")]


def test_a_room_without_points_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="no points"):
        load_room(write_room(tmp_path, {"wall_1.txt": b"\n\n"}), on_bad_line="skip")


def test_unknown_columns_are_an_error_naming_the_count(tmp_path: Path) -> None:
    # A copy with labels as a seventh column, or normals: not the S3DIS layout.
    room_dir = write_room(tmp_path, {"wall_1.txt": b"1.0 2.0 3.0 1 2 3 2\n"})
    with pytest.raises(DataFormatError, match=r"wall_1\.txt, line 1: expected 6 numbers \(x y z r g b\), found 7"):
        load_room(room_dir)


def test_non_utf8_bytes_are_an_error_naming_the_byte(tmp_path: Path) -> None:
    room_dir = write_room(tmp_path, {"wall_1.txt": GOOD + b"1.0 2.0 3.0 1 2 \xff3\n"})
    with pytest.raises(DataFormatError, match=r"line 3: .*byte 0xff at column 17 is not ASCII"):
        load_room(room_dir)


def test_bad_policy_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="on_bad_line"):
        load_room(write_room(tmp_path, {"wall_1.txt": GOOD}), on_bad_line="ignore")  # type: ignore[arg-type]


def test_a_coordinate_beyond_float32_is_a_bad_line_under_the_policy(tmp_path: Path) -> None:
    # 1e39 is a finite float64 but infinite in float32, the room's dtype.
    room_dir = write_room(tmp_path, {"wall_1.txt": GOOD + b"1e39 1 2 3 4 5\n"})
    with pytest.raises(DataFormatError, match=r"wall_1\.txt, line 3: field 1 \(x\) is \"1e39\", beyond float32's range"):
        load_room(room_dir)
    room = load_room(room_dir, on_bad_line="skip")
    assert len(room) == 2 and np.isfinite(room.xyz).all()
    assert [(e.line, e.action, e.text) for e in room.report] == [(3, "skipped", "1e39 1 2 3 4 5")]


def test_a_room_wider_than_float32_names_its_farthest_point(tmp_path: Path) -> None:
    room_dir = write_room(tmp_path, {"chair_1.txt": b"-3e38 0 0 1 1 1\n", "wall_1.txt": GOOD + b"3e38 0 0 1 1 1\n"})
    with pytest.raises(DataFormatError, match=r"wall_1\.txt, line 3: .*float32"):
        load_room(room_dir)


def test_a_room_keeps_pointnets_float64_shift_and_its_files(tmp_path: Path) -> None:
    lines = b"10.001 -3.337 0.5 1 2 3\n15.609 39.505 2.214 4 5 6\n"
    room = load_room(write_room(tmp_path, {"wall_1.txt": lines, "beam_1.txt": b"12.1 1.2 1.0 7 8 9\n"}))
    raw = np.array([[12.1, 1.2], [10.001, -3.337], [15.609, 39.505]])  # beam_1 first
    assert room.xy64 is not None and room.xy64.dtype == np.float64
    np.testing.assert_array_equal(room.xy64, raw - raw.min(axis=0))
    np.testing.assert_array_equal(room.xyz[:, :2], (raw - raw.min(axis=0)).astype(np.float32))
    annotations = tmp_path / "Area_9" / "office_1" / "Annotations"
    assert room.sources == [(str(annotations / "beam_1.txt"), 0), (str(annotations / "wall_1.txt"), 1)]


@pytest.mark.parametrize(
    ("name", "make", "words"),
    [
        ("wal_1.txt", lambda p: p.write_bytes(GOOD), "class \"wal\" is not one of the 13"),
        ("wall_2.TXT", lambda p: p.write_bytes(GOOD), "lower-case .txt"),
        ("door_1.txt", lambda p: p.symlink_to(p.with_name("gone.txt")), "dangling symlink"),
        ("door_2.txt", lambda p: p.symlink_to(p), "symlink that cannot be followed"),
        ("door_3.txt", lambda p: p.symlink_to("/dev/zero"), "a symlink to a character device"),
        ("door_4.txt", lambda p: os.mkfifo(p), "FIFO"),
        ("door_5.txt", lambda p: p.mkdir(), "a folder"),
    ],
)
def test_an_entry_that_looks_like_an_annotation_but_cannot_be_read_is_refused_or_reported(
    tmp_path: Path, name: str, make: Callable[[Path], object], words: str
) -> None:
    room_dir = write_room(tmp_path, {"wall_1.txt": GOOD, "stairs_1.txt": b"1 1 1 2 2 2\n"})
    entry = room_dir / "Annotations" / name
    make(entry)
    # Never opened: a FIFO or /dev/zero would hang the reader.
    with pytest.raises(DataFormatError, match=re.escape(f"{name}: ") + ".*" + re.escape(words)) as refused:
        load_room(room_dir)
    assert ", line" not in str(refused.value)  # a fault of the whole file names no line
    room = load_room(room_dir, on_bad_line="skip")
    assert len(room) == 3  # wall_1 (2 points) and stairs_1 (clutter)
    assert [(e.file, e.line, e.action) for e in room.report] == [(str(entry), 0, "skipped")]
    assert words in room.report[0].detail


def test_other_entries_are_reported_as_not_read_and_stairs_is_clutter_silently(tmp_path: Path) -> None:
    room_dir = write_room(tmp_path, {"wall_1.txt": GOOD, "stairs_1.txt": b"1 1 1 2 2 2\n", "notes.md": b"x", "._wall_1.txt": b"\x00\x05"})
    room = load_room(room_dir)
    assert room.label.tolist() == [CLASSES.index("clutter"), CLASSES.index("wall"), CLASSES.index("wall")]
    reported = {Path(e.file).name: e.detail for e in room.report}
    assert set(reported) == {"notes.md", "._wall_1.txt"}
    assert all("not read" in detail for detail in reported.values())
