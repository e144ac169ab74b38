"""predict on scan files read through contextnet3d.scenes: LAS written by laspy
(with and without colour), PLY written by plyfile, and the real samples in
../shared/data/scans. Every original point is labelled in the file's order (a
height probe makes each label a known function of the point), the PLY holds the
input's coordinates, and the labelled LAS copy reads back in laspy with every
other dimension and header field of the input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contextnet3d.inference import PredictOptions, Predictor, label_files
from contextnet3d.s3dis import CLASSES

from .conftest import HeightProbe

laspy = pytest.importorskip("laspy", reason="laspy (the test extra) writes and reads the LAS files")
plyfile = pytest.importorskip("plyfile", reason="plyfile (the test extra) writes and reads the PLY files")

K = len(CLASSES)
#: Header fields a labelled copy keeps (point counts and bounds included).
HEADER_FIELDS = (
    "version", "file_source_id", "global_encoding", "uuid", "system_identifier", "generating_software",
    "creation_date", "scales", "offsets", "mins", "maxs", "point_count", "number_of_points_by_return",
)  # fmt: skip


def probe(channels: str, z_range: float, num_point: int = 64) -> tuple[Predictor, float]:
    """A network whose class is the point's shifted height in steps of
    ``z_range / (K - 1)``, and that step."""
    step = max(z_range, 1e-6) / (K - 1)
    return Predictor.from_model(HeightProbe(K, step), channels=channels, num_point=num_point, class_names=list(CLASSES)), step


def check_labels_follow_the_points(labels: np.ndarray, z: np.ndarray, step: float) -> None:
    """Label i is point i's height class: the count and the order are right."""
    assert labels.shape == z.shape
    t = (z - z.min()) / step
    expected = np.clip(np.rint(t), 0, K - 1)
    # Only points within rounding of a class boundary may go either way.
    clear = np.abs(t - np.rint(t)) < 0.49
    assert clear.mean() > 0.9
    np.testing.assert_array_equal(labels[clear], expected[clear])


def check_ply_holds_the_input_points(path: Path, xyz: np.ndarray, labels: np.ndarray) -> None:
    vertex = plyfile.PlyData.read(str(path))["vertex"]
    assert vertex.count == len(xyz)
    for axis, name in enumerate("xyz"):
        # x, y are kept in float64; z went through the float32 shifted scene.
        np.testing.assert_allclose(vertex[name], xyz[:, axis], rtol=0, atol=1e-9 if name != "z" else 1e-4)
    np.testing.assert_array_equal(vertex["label"], labels)


def check_las_copy(source: Path, copy: Path, labels: np.ndarray) -> None:
    """The copy is the source with its classification set to ``labels``."""
    original, labelled = laspy.read(source), laspy.read(copy)
    for field in HEADER_FIELDS:
        a, b = getattr(original.header, field), getattr(labelled.header, field)
        if field == "global_encoding":
            a, b = a.value, b.value
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=field)
        else:
            assert a == b, field
    assert labelled.header.point_format.id == original.header.point_format.id
    assert [v.user_id for v in labelled.header.vlrs] == [v.user_id for v in original.header.vlrs]
    names = list(original.point_format.dimension_names)
    assert list(labelled.point_format.dimension_names) == names
    for name in names:
        if name == "classification":
            continue
        np.testing.assert_array_equal(np.asarray(labelled[name]), np.asarray(original[name]), err_msg=name)
    np.testing.assert_array_equal(np.asarray(labelled.classification), labels)


def write_las(
    path: Path, *, colour: bool, n: int = 3000, seed: int = 0, classified: bool = True, extended: bool = False
) -> laspy.LasData:
    """A survey-like LAS: UTM-sized offsets, millimetre scales, every usual
    attribute filled, an extra-bytes dimension and a VLR; LAS 1.2 point format
    3 (1 without colour), or LAS 1.4 point format 7 (6) where ``extended``."""
    rng = np.random.default_rng(seed)
    if extended:
        header = laspy.LasHeader(point_format=7 if colour else 6, version="1.4")
    else:
        header = laspy.LasHeader(point_format=3 if colour else 1, version="1.2")
    header.offsets = np.array([500_000.0, 5_000_000.0, 100.0])
    header.scales = np.array([0.001, 0.001, 0.001])
    header.system_identifier = "contextnet3d tests"
    header.generating_software = "laspy"
    header.add_extra_dim(laspy.ExtraBytesParams(name="range", type=np.float32))
    header.vlrs.append(laspy.VLR(user_id="contextnet3d", record_id=7, description="a kept VLR", record_data=b"hello"))
    las = laspy.LasData(header)
    las.x = 500_012.0 + rng.uniform(0, 6, n)
    las.y = 5_000_040.0 + rng.uniform(0, 4, n)
    # Heights away from the probe's class boundaries.
    las.z = 100.0 + rng.integers(0, K, n) * 0.25 + rng.uniform(-0.08, 0.08, n) + 0.1
    las.intensity = rng.integers(0, 65535, n).astype(np.uint16)
    las.return_number = rng.integers(1, 3, n).astype(np.uint8)
    las.number_of_returns = np.full(n, 2, np.uint8)
    if extended:
        las.scan_angle = rng.integers(-3000, 3000, n).astype(np.int16)
    else:
        las.scan_angle_rank = rng.integers(-20, 20, n).astype(np.int8)
    las.user_data = rng.integers(0, 255, n).astype(np.uint8)
    las.point_source_id = rng.integers(0, 9, n).astype(np.uint16)
    las.gps_time = rng.uniform(0, 1e5, n)
    las.classification = rng.integers(0, K, n).astype(np.uint8) if classified else np.zeros(n, np.uint8)
    las["range"] = rng.uniform(0, 50, n).astype(np.float32)
    if colour:
        las.red, las.green, las.blue = (rng.integers(0, 65535, n).astype(np.uint16) for _ in range(3))
    las.write(str(path))
    return laspy.read(str(path))


@pytest.mark.parametrize("tiled", [False, True], ids=["whole", "tiled"])
def test_a_coloured_las_is_labelled_point_for_point_and_written_back_with_everything_else_kept(
    tmp_path: Path, tiled: bool
) -> None:
    source = tmp_path / "survey.las"
    las = write_las(source, colour=True)
    predictor, step = probe("xyzrgb", float(las.z.max() - las.z.min()))
    out = tmp_path / "out"
    summary = label_files(
        predictor, [source], out, options=PredictOptions(batch_size=16), tile_size=2.0 if tiled else None,
        label_map="identity",
    )[0]  # fmt: skip
    labels = np.load(out / "survey.labels.npy")
    z = np.asarray(las.z, np.float64)
    check_labels_follow_the_points(labels, z, step)
    xyz = np.stack([las.x, las.y, las.z], axis=1).astype(np.float64)
    check_ply_holds_the_input_points(out / "survey.ply", xyz, labels)
    check_las_copy(source, out / "survey.las", labels)
    # The file's classification holds class numbers here (identity map): scored on every point.
    assert summary["points"] == len(las) and summary["scores"]["scored_points"] == len(las)
    truth = np.asarray(las.classification, np.int64)
    assert summary["scores"]["overall_accuracy"] == pytest.approx(float(np.mean(labels == truth)))


@pytest.mark.parametrize("tiled", [False, True], ids=["whole", "tiled"])
def test_a_las_classification_is_scored_only_through_a_label_map(tmp_path: Path, tiled: bool) -> None:
    import json

    source = tmp_path / "survey.las"
    las = write_las(source, colour=True, n=2500, seed=7)
    predictor, _ = probe("xyzrgb", float(las.z.max() - las.z.min()))
    tile_size = 2.0 if tiled else None
    # ASPRS codes are not S3DIS classes: counted, never scored as if they were.
    plain = label_files(predictor, [source], tmp_path / "plain", tile_size=tile_size)[0]
    assert plain["scores"] is None and "--label-map" in plain["scores_skipped"]
    # A map by class name; codes it leaves out are not scored.
    mapping = {2: "floor", 6: "wall", 9: "chair"}
    (tmp_path / "map.json").write_text(json.dumps({str(code): name for code, name in mapping.items()}))
    mapped = label_files(predictor, [source], tmp_path / "mapped", tile_size=tile_size, label_map=tmp_path / "map.json")[0]
    labels = np.load(tmp_path / "mapped" / "survey.labels.npy")
    codes = np.asarray(las.classification, np.int64)
    truth = np.array([CLASSES.index(mapping[c]) if c in mapping else -1 for c in codes.tolist()])
    known = truth >= 0
    scores = mapped["scores"]
    assert scores["scored_points"] == int(known.sum()) and 0 < known.sum() < len(las)
    assert scores["overall_accuracy"] == pytest.approx(float(np.mean(labels[known] == truth[known])))
    confusion = np.zeros((K, K), np.int64)
    np.add.at(confusion, (truth[known], labels[known]), 1)
    assert scores["confusion"] == confusion.tolist()
    assert scores["truth"] == f"--label-map {tmp_path / 'map.json'}"


def test_a_label_map_naming_a_class_the_network_lacks_is_refused(tmp_path: Path) -> None:
    from contextnet3d.inference.truth import LabelMap

    (tmp_path / "map.yaml").write_text("2: floor\n6: roof\n")
    with pytest.raises(ValueError, match=r"map\.yaml: code 6 maps to 'roof'"):
        LabelMap.read(tmp_path / "map.yaml", list(CLASSES))
    (tmp_path / "bad.json").write_text('{"300": "floor"}')
    with pytest.raises(ValueError, match=r"bad\.json: code '300' is not a label code"):
        LabelMap.read(tmp_path / "bad.json", list(CLASSES))
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"list\.json: expected a mapping"):
        LabelMap.read(tmp_path / "list.json", list(CLASSES))
    table = LabelMap.read(tmp_path / "map.yaml", ["floor", "roof"]).table
    assert table[2] == 0 and table[6] == 1 and (np.delete(table, [2, 6]) == -1).all()


def test_tiled_and_whole_runs_write_the_same_las_copy(tmp_path: Path) -> None:
    source = tmp_path / "survey.las"
    las = write_las(source, colour=True, n=2000, seed=5)
    predictor, _ = probe("xyzrgb", float(las.z.max() - las.z.min()))
    label_files(predictor, [source], tmp_path / "whole")
    label_files(predictor, [source], tmp_path / "tiled", tile_size=1.5)
    np.testing.assert_array_equal(np.load(tmp_path / "whole" / "survey.labels.npy"), np.load(tmp_path / "tiled" / "survey.labels.npy"))
    assert (tmp_path / "whole" / "survey.las").read_bytes() == (tmp_path / "tiled" / "survey.las").read_bytes()


def test_a_las_without_colour_is_labelled_by_an_xyz_network(tmp_path: Path) -> None:
    source = tmp_path / "bare.las"
    las = write_las(source, colour=False, classified=False, seed=1)
    predictor, step = probe("xyz", float(las.z.max() - las.z.min()))
    summary = label_files(predictor, [source], tmp_path / "out")[0]
    labels = np.load(tmp_path / "out" / "bare.labels.npy")
    check_labels_follow_the_points(labels, np.asarray(las.z, np.float64), step)
    check_las_copy(source, tmp_path / "out" / "bare.las", labels)
    # All class 0 ("never classified"): no ground truth to score against.
    assert summary["points"] == len(las) and "scores" not in summary


@pytest.mark.parametrize("tiled", [False, True], ids=["whole", "tiled"])
def test_a_checkpoint_needing_colour_refuses_a_las_without_it_naming_both(
    tiny_run: tuple[Path, Path], tmp_path: Path, tiled: bool
) -> None:
    _, run = tiny_run
    source = tmp_path / "bare.las"
    write_las(source, colour=False, n=200)
    with pytest.raises(ValueError, match=r"bare\.las has no colour.*best\.pt.*pointnet9"):
        label_files(run, [source], tmp_path / "out", device="cpu", tile_size=2.0 if tiled else None)
    assert not list((tmp_path / "out").glob("bare*"))


def test_a_big_endian_plyfile_ply_is_labelled_point_for_point(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    n = 2500
    vertex = np.empty(
        n, dtype=[("x", ">f8"), ("y", ">f8"), ("z", ">f4"), ("intensity", ">f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
    )
    vertex["x"] = 320_000.0 + rng.uniform(0, 5, n)
    vertex["y"] = 4_100_000.0 + rng.uniform(0, 3, n)
    vertex["z"] = rng.integers(0, K, n) * 0.2 + rng.uniform(-0.06, 0.06, n) + 2.0
    vertex["intensity"] = rng.uniform(0, 1, n)
    for name in ("red", "green", "blue"):
        vertex[name] = rng.integers(0, 256, n)
    source = tmp_path / "scan.ply"
    plyfile.PlyData([plyfile.PlyElement.describe(vertex, "vertex")], byte_order=">").write(str(source))
    z = vertex["z"].astype(np.float64)
    predictor, step = probe("pointnet9", float(z.max() - z.min()))
    summary = label_files(predictor, [source], tmp_path / "out")[0]
    labels = np.load(tmp_path / "out" / "scan.labels.npy")
    check_labels_follow_the_points(labels, z, step)
    xyz = np.stack([vertex["x"], vertex["y"], z], axis=1)
    check_ply_holds_the_input_points(tmp_path / "out" / "scan.ply", xyz, labels)
    assert summary["points"] == n and not (tmp_path / "out" / "scan.las").exists()


SAMPLES = ("1.2-with-color.las", "autzen_trim.las", "colors.ply", "bunny.pcd")


@pytest.mark.parametrize("name", SAMPLES)
def test_the_real_sample_scans_are_labelled_point_for_point(shared_data: Path, tmp_path: Path, name: str) -> None:
    from contextnet3d.scenes import read_scene

    source = shared_data / "scans" / name
    if not source.is_file():
        pytest.skip(f"sample scan {source} not found")
    scene = read_scene(source)
    original = scene.points64()
    extent = float(np.ptp(original[:, :2], axis=0).max())
    # Blocks sized to the scan (the aerial samples are in feet, the bunny in
    # metres), about 30 a side: what a user labelling them would choose.
    block = extent / 15
    predictor, step = probe("xyz", float(np.ptp(original[:, 2])))
    options = PredictOptions(block_size=block, stride=block / 2, batch_size=64)
    summary = label_files(predictor, [source], tmp_path / "out", options=options, label_map="identity")[0]
    stem = tmp_path / "out" / source.stem
    labels = np.load(stem.with_name(stem.name + ".labels.npy"))
    check_labels_follow_the_points(labels, original[:, 2], step)
    check_ply_holds_the_input_points(stem.with_name(stem.name + ".ply"), original, labels)
    assert summary["points"] == len(scene)
    if source.suffix == ".las":
        check_las_copy(source, stem.with_name(stem.name + ".las"), labels)
        # ASPRS codes: with the identity map those that are class numbers are scored.
        truth = np.asarray(laspy.read(source).classification, np.int64)
        known = truth < K
        assert summary["scores"]["scored_points"] == int(known.sum()) > 0
        assert summary["scores"]["overall_accuracy"] == pytest.approx(float(np.mean(labels[known] == truth[known])))


def test_the_command_line_labels_a_las_tile_by_tile_and_names_a_truncated_one(
    tiny_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from contextnet3d.cli import main

    _, run = tiny_run
    source = tmp_path / "survey.las"
    las = write_las(source, colour=True, n=1500, seed=8)
    out = tmp_path / "out"
    assert main(["predict", str(run), str(source), "--out", str(out), "--device", "cpu", "--tile-size", "2", "-q"]) == 0
    labels = np.load(out / "survey.labels.npy")
    assert labels.shape == (len(las),)
    check_las_copy(source, out / "survey.las", labels)
    broken = tmp_path / "broken.las"
    broken.write_bytes(source.read_bytes()[: len(source.read_bytes()) // 2])
    assert main(["predict", str(run), str(broken), "--out", str(tmp_path / "o2"), "--device", "cpu"]) == 1
    err = capsys.readouterr().err
    assert "broken.las" in err and "truncated" in err


def test_a_laz_input_gets_a_laz_copy_with_everything_else_kept(tmp_path: Path) -> None:
    pytest.importorskip("lazrs", reason="lazrs lets laspy write LAZ")
    source = tmp_path / "survey.laz"
    las = write_las(source, colour=True, n=2500, seed=6)
    predictor, step = probe("xyzrgb", float(las.z.max() - las.z.min()))
    label_files(predictor, [source], tmp_path / "out", tile_size=2.0)
    labels = np.load(tmp_path / "out" / "survey.labels.npy")
    check_labels_follow_the_points(labels, np.asarray(las.z, np.float64), step)
    copy = tmp_path / "out" / "survey.laz"
    assert copy.read_bytes()[:4] == b"LASF" and laspy.read(copy).header.are_points_compressed
    check_las_copy(source, copy, labels)


def test_a_las_1_4_extended_format_is_labelled_and_written_back_with_everything_else_kept(tmp_path: Path) -> None:
    source = tmp_path / "survey14.las"
    las = write_las(source, colour=True, n=2000, seed=9, extended=True)
    predictor, step = probe("xyzrgb", float(las.z.max() - las.z.min()))
    label_files(predictor, [source], tmp_path / "out")
    labels = np.load(tmp_path / "out" / "survey14.labels.npy")
    check_labels_follow_the_points(labels, np.asarray(las.z, np.float64), step)
    check_las_copy(source, tmp_path / "out" / "survey14.las", labels)
