"""predict_scene labels every original point of a real room: count and order,
probabilities equal to a plain loop over the same blocks, tiled equal to untiled,
and inputs the network cannot take refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from contextnet3d import kd_order
from contextnet3d.inference import CheckpointMismatch, CoverOptions, PredictOptions, Predictor, SceneArrays, cover_scene, predict_scene
from contextnet3d.inference.tiles import ArraySource, predict_tiled
from contextnet3d.s3dis import CLASSES, Room

from .conftest import HeightProbe, room_arrays, seeded_predictor


def test_every_original_point_gets_its_own_label_in_the_rooms_order(real_room: Room) -> None:
    # The probe's class is a function of each point's height: a label in the
    # wrong place or a point left out shows at once.
    step = 0.25
    probe = Predictor.from_model(HeightProbe(len(CLASSES), step), channels="xyz", num_point=256, class_names=list(CLASSES))
    prediction = predict_scene(probe, real_room, PredictOptions(batch_size=8))
    expected = np.clip(np.rint(real_room.xyz[:, 2].astype(np.float64) / step), 0, len(CLASSES) - 1)
    assert prediction.labels.shape == (len(real_room),)
    # Only points within rounding of a class boundary may differ (float32 logits).
    near = np.abs(real_room.xyz[:, 2] / step - np.rint(real_room.xyz[:, 2] / step)) > 0.49
    np.testing.assert_array_equal(prediction.labels[~near], expected[~near])


def plain_loop_probabilities(predictor: Predictor, arrays: SceneArrays, options: CoverOptions) -> np.ndarray:
    """The mean softmax per point, computed pass by pass with nothing batched:
    the 9 channels written out from their definition, one forward per pass, a
    point repeated within a pass averaged there and counted once."""
    cover = cover_scene(arrays.xy64, arrays.xy64.max(axis=0), options)
    xyz, rgb = arrays.xyz, arrays.rgb
    maxima = xyz.max(axis=0).astype(np.float64)
    sums = np.zeros((len(xyz), predictor.num_classes))
    counts = np.zeros(len(xyz))
    for q in range(cover.num_passes):
        members = cover.pass_points[q]
        p = xyz[members].astype(np.float64)
        features = np.zeros((len(members), 9), np.float32)
        features[:, 0] = p[:, 0] - (p[:, 0].min() + 0.5)
        features[:, 1] = p[:, 1] - (p[:, 1].min() + 0.5)
        features[:, 2] = xyz[members, 2]
        features[:, 3:6] = rgb[members] / 255.0
        features[:, 6:9] = p / maxima
        order = kd_order(np.ascontiguousarray(features[:, :3]))
        with torch.no_grad():
            logits = predictor.model(torch.from_numpy(features[order][None]))[0]
        probabilities = torch.softmax(logits, -1).numpy()
        per_point: dict[int, list[np.ndarray]] = {}
        for slot, at in enumerate(order):
            per_point.setdefault(int(members[at]), []).append(probabilities[slot])
        for point, values in per_point.items():
            sums[point] += np.mean(values, axis=0)
            counts[point] += 1
    return sums / counts[:, None]


def test_probabilities_equal_a_plain_loop_over_the_same_blocks(real_room: Room) -> None:
    predictor = seeded_predictor(num_point=512)
    arrays, _ = room_arrays(real_room)
    options = PredictOptions(stride=1.0, batch_size=8, seed=2)
    prediction = predict_scene(predictor, arrays, options)
    expected = plain_loop_probabilities(predictor, arrays, options.cover(512))
    assert prediction.probabilities is not None and prediction.probabilities.dtype == np.float32
    np.testing.assert_allclose(prediction.probabilities, expected, atol=2e-6, rtol=0)
    np.testing.assert_array_equal(prediction.labels, prediction.probabilities.argmax(axis=1))
    np.testing.assert_allclose(prediction.probabilities.sum(axis=1), 1.0, atol=1e-5)


def test_the_result_does_not_depend_on_the_batch_size(real_room: Room) -> None:
    predictor = seeded_predictor()
    a = predict_scene(predictor, real_room, PredictOptions(batch_size=4, stride=1.0))
    b = predict_scene(predictor, real_room, PredictOptions(batch_size=7, stride=1.0))
    np.testing.assert_allclose(a.probabilities, b.probabilities, atol=1e-6)


def test_tiled_labels_and_probabilities_equal_the_untiled_ones_exactly(real_room: Room, tmp_path: Path) -> None:
    predictor = seeded_predictor()
    arrays, xyz64 = room_arrays(real_room)
    options = PredictOptions(batch_size=8)
    whole = predict_scene(predictor, arrays, options)
    labels = np.full(len(arrays.xyz), -1, np.int64)
    probabilities = np.zeros((len(labels), len(CLASSES)), np.float32)
    source = ArraySource(xyz64, real_room.rgb, real_room.label.astype(np.int64), "room")
    result = predict_tiled(
        predictor, source, options, tile_size=1.7, work_dir=tmp_path / "tiles",
        labels_out=labels, probabilities_out=probabilities, chunk_points=25_000,
    )  # fmt: skip
    assert result.tiles > 4  # the test means something only with several tiles
    np.testing.assert_array_equal(labels, whole.labels)
    np.testing.assert_array_equal(probabilities, whole.probabilities)
    assert result.predicted_counts.tolist() == np.bincount(whole.labels, minlength=len(CLASSES)).tolist()
    assert not (tmp_path / "tiles").exists()


def test_a_scene_without_colour_is_refused_by_a_colour_network_naming_both() -> None:
    predictor = seeded_predictor("xyzrgb")
    xyz = np.random.default_rng(0).uniform(0, 2, (500, 3)).astype(np.float32)
    scene = SceneArrays(xyz, xyz[:, :2].astype(np.float64), None, None, "scan_without_colour.las")
    with pytest.raises(CheckpointMismatch, match=r"scan_without_colour\.las.*<in-memory model>.*xyzrgb"):
        predict_scene(predictor, scene)


def test_an_xyz_network_labels_a_scene_without_colour() -> None:
    predictor = seeded_predictor("xyz")
    xyz = np.random.default_rng(0).uniform(0, 2, (700, 3)).astype(np.float32)
    prediction = predict_scene(predictor, SceneArrays(xyz, xyz[:, :2].astype(np.float64), None, None, "s"))
    assert prediction.labels.shape == (700,)
