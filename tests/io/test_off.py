"""read_off: the OFF layouts ModelNet40 uses, and its faults."""

from __future__ import annotations

import numpy as np
import pytest

from contextnet3d.io import read_off
from contextnet3d.io.off import OffFormatError


def write(tmp_path, text: str):
    path = tmp_path / "mesh.off"
    path.write_text(text)
    return path


def test_counts_on_their_own_line(tmp_path):
    v, f = read_off(write(tmp_path, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"))
    np.testing.assert_array_equal(v, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(f, [[0, 1, 2]])
    assert v.dtype == np.float64 and f.dtype == np.int64


def test_counts_glued_to_the_keyword_and_comments(tmp_path):
    text = "OFF4 1 0\n# a comment\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\n4 0 1 2 3  # a quad\n"
    v, f = read_off(write(tmp_path, text))
    assert v.shape == (4, 3)
    # The quad becomes a fan of two triangles sharing its first corner.
    np.testing.assert_array_equal(f, [[0, 1, 2], [0, 2, 3]])


def test_a_real_modelnet40_mesh(shared_data):
    v, f = read_off(shared_data / "modelnet40" / "off" / "airplane_0001.off")
    assert v.shape == (27817, 3) and f.shape == (54303, 3)
    np.testing.assert_allclose(v[0], [26.2332, 40.0552, 80.1577])
    np.testing.assert_array_equal(f[-1], [27815, 27814, 27813])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("PLY\n", r"must start with 'OFF'"),
        ("OFF\nthree one zero\n", r"line 2: expected 'V F E' counts"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n", r"truncated"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", r"line 6: face names vertex 7, but the mesh has 3"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", r"line 6: a face needs k >= 3"),
        ("OFF\n3 1 0\n0 0\n1 0 0\n0 1 0\n3 0 1 2\n", r"line 3: a vertex needs 3 coordinates"),
        ("OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n", r"line 4: a vertex needs 3 coordinates \(numbers\), got '1 x 0'"),
    ],
)
def test_faults_name_the_line(tmp_path, text, message):
    with pytest.raises(OffFormatError, match=message):
        read_off(write(tmp_path, text))
