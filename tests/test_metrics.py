"""Metrics against hand-computed examples (reference-semantics.md, "Evaluation" and
ShapeNet part "mIoU"): pooled confusion counts, IoU = TP / (TP + FP + FN), mean
class accuracy, part IoU with absent parts scoring 1, instance vs class mIoU.

Every expected number below was counted by hand from the small examples written
next to it, not produced by the code under test."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import polars as pl
import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from contextnet3d.metrics import ConfusionMatrix, PartSegmentationIoU, format_table, write_results

# Three classes, ten points, counted on paper:
#   ground truth 0 (4 points) predicted 0, 0, 0, 1
#   ground truth 1 (3 points) predicted 1, 1, 2
#   ground truth 2 (3 points) predicted 2, 0, 0
TARGET_3 = [0, 0, 0, 0, 1, 1, 1, 2, 2, 2]
PRED_3 = [0, 0, 0, 1, 1, 1, 2, 2, 0, 0]
# rows ground truth, columns prediction
MATRIX_3 = [
    [3, 1, 0],
    [0, 2, 1],
    [2, 0, 1],
]
# TP = 3 + 2 + 1 = 6 of 10 points.
OA_3 = 6 / 10
CLASS_ACC_3 = [3 / 4, 2 / 3, 1 / 3]
# class 0: TP 3, FP 2 (two 2s predicted 0), FN 1  -> 3 / 6
# class 1: TP 2, FP 1 (a 0 predicted 1), FN 1 -> 2 / 4
# class 2: TP 1, FP 1 (a 1 predicted 2), FN 2 -> 1 / 4
IOU_3 = [3 / 6, 2 / 4, 1 / 4]
MIOU_3 = (3 / 6 + 2 / 4 + 1 / 4) / 3
MACC_3 = (3 / 4 + 2 / 3 + 1 / 3) / 3


def test_confusion_matrix_matches_a_hand_count() -> None:
    metric = ConfusionMatrix(3)
    metric.update(torch.tensor(PRED_3), torch.tensor(TARGET_3))
    assert metric.matrix.dtype == torch.int64
    assert metric.matrix.tolist() == MATRIX_3
    assert metric.total == 10
    assert metric.overall_accuracy == pytest.approx(OA_3, abs=1e-12)
    np.testing.assert_allclose(metric.class_accuracy, CLASS_ACC_3, rtol=0, atol=1e-12)
    assert metric.mean_class_accuracy == pytest.approx(MACC_3, abs=1e-12)
    np.testing.assert_allclose(metric.iou, IOU_3, rtol=0, atol=1e-12)
    assert metric.miou == pytest.approx(MIOU_3, abs=1e-12)
    assert metric.classes_in_miou == 3


def test_pooled_counts_do_not_depend_on_batching() -> None:
    # The hand example fed in uneven pieces and shapes gives the same pooled matrix.
    one_go = ConfusionMatrix(3)
    one_go.update(PRED_3, TARGET_3)
    pieces = ConfusionMatrix(3)
    for start, stop in [(0, 3), (3, 4), (4, 4), (4, 10)]:
        pieces.update(np.array(PRED_3[start:stop]), np.array(TARGET_3[start:stop]))
    assert pieces.matrix.tolist() == MATRIX_3 == one_go.matrix.tolist()
    # Pooled mIoU is not the mean of per-batch mIoUs: batch [0, 4) alone has IoU
    # class 0: 3 / 4, class 1: 0 / 1 (predicted once, never true), class 2 absent -> 3 / 8.
    first = ConfusionMatrix(3)
    first.update(PRED_3[:4], TARGET_3[:4])
    assert first.miou == pytest.approx((3 / 4 + 0) / 2, abs=1e-12)
    assert pieces.miou == pytest.approx(MIOU_3, abs=1e-12)


def test_random_batches_pool_to_the_single_batch_matrix() -> None:
    generator = np.random.default_rng(7)
    target = generator.integers(0, 13, size=(6, 4096))
    pred = np.where(generator.random(target.shape) < 0.6, target, generator.integers(0, 13, size=target.shape))
    pooled = ConfusionMatrix(13)
    pooled.update(pred, target)
    batched = ConfusionMatrix(13)
    for block in range(6):
        batched.update(torch.from_numpy(pred[block]), torch.from_numpy(target[block]))
    assert torch.equal(pooled.matrix, batched.matrix)
    # An independent count: np.add.at over (target, pred) pairs.
    expected = np.zeros((13, 13), dtype=np.int64)
    np.add.at(expected, (target.ravel(), pred.ravel()), 1)
    assert pooled.matrix.numpy().tolist() == expected.tolist()


def test_numpy_and_torch_inputs_give_the_same_counts() -> None:
    from_torch = ConfusionMatrix(3)
    from_torch.update(torch.tensor(PRED_3, dtype=torch.int32).reshape(2, 5), torch.tensor(TARGET_3).reshape(2, 5))
    from_numpy = ConfusionMatrix(3)
    read_only = np.array(TARGET_3, dtype=np.uint8)
    read_only.flags.writeable = False  # as memory-mapped labels are; must not warn
    from_numpy.update(np.array(PRED_3, dtype=np.int16), read_only)
    assert from_torch.matrix.tolist() == MATRIX_3 == from_numpy.matrix.tolist()
    reversed_views = ConfusionMatrix(3)
    reversed_views.update(np.array(PRED_3[::-1])[::-1], np.array(TARGET_3[::-1])[::-1])
    assert reversed_views.matrix.tolist() == MATRIX_3


def test_ignore_index_drops_those_points() -> None:
    metric = ConfusionMatrix(3, ignore_index=255)
    # Padding points carry any prediction (even one out of range): not counted.
    metric.update(PRED_3 + [1, 2, 9], TARGET_3 + [255, 255, 255])
    assert metric.matrix.tolist() == MATRIX_3
    negative = ConfusionMatrix(3, ignore_index=-1)
    negative.update(PRED_3 + [0], TARGET_3 + [-1])
    assert negative.matrix.tolist() == MATRIX_3


def test_a_class_absent_from_ground_truth_and_prediction_is_left_out_of_the_means() -> None:
    # The hand example with a fourth class that nobody predicts and nothing is.
    metric = ConfusionMatrix(4)
    metric.update(PRED_3, TARGET_3)
    assert math.isnan(metric.iou[3])
    assert math.isnan(metric.class_accuracy[3])
    np.testing.assert_allclose(metric.iou[:3], IOU_3, rtol=0, atol=1e-12)
    # Mean over the three present classes (counting it as 0 would give 1.25 / 4).
    assert metric.miou == pytest.approx(MIOU_3, abs=1e-12)
    assert metric.mean_class_accuracy == pytest.approx(MACC_3, abs=1e-12)
    assert metric.classes_in_miou == 3
    assert metric.as_dict()["iou"]["3"] is None


def test_a_class_only_predicted_or_only_true_counts_as_zero_iou() -> None:
    # ground truth [0, 0, 1]; prediction [0, 2, 0]:
    # class 0: TP 1, FP 1, FN 1 -> 1 / 3; class 1: TP 0, FN 1 -> 0; class 2: TP 0, FP 1 -> 0.
    metric = ConfusionMatrix(3)
    metric.update([0, 2, 0], [0, 0, 1])
    np.testing.assert_allclose(metric.iou, [1 / 3, 0, 0], rtol=0, atol=1e-12)
    assert metric.miou == pytest.approx(1 / 9, abs=1e-12)
    # class accuracy: 1 / 2, 0 / 1, and no ground truth for class 2 (left out).
    np.testing.assert_allclose(metric.class_accuracy[:2], [1 / 2, 0], rtol=0, atol=1e-12)
    assert math.isnan(metric.class_accuracy[2])
    assert metric.mean_class_accuracy == pytest.approx(1 / 4, abs=1e-12)


def test_an_empty_matrix_has_no_metrics_and_says_so_without_warning() -> None:
    metric = ConfusionMatrix(3)
    metric.update(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    assert metric.total == 0
    assert math.isnan(metric.overall_accuracy) and math.isnan(metric.miou)
    assert math.isnan(metric.mean_class_accuracy)
    assert metric.as_dict()["miou"] is None


def test_merge_pools_two_matrices() -> None:
    first, second = ConfusionMatrix(3), ConfusionMatrix(3)
    first.update(PRED_3[:5], TARGET_3[:5])
    second.update(PRED_3[5:], TARGET_3[5:])
    assert (first + second).matrix.tolist() == MATRIX_3
    assert first.merge(second).miou == pytest.approx(MIOU_3, abs=1e-12)
    # The operands are unchanged.
    assert first.total == 5 and second.total == 5
    with pytest.raises(ValueError, match="4-class matrix into a 3-class"):
        first.merge(ConfusionMatrix(4))


def test_as_dict_is_plain_json_and_round_trips_through_from_matrix() -> None:
    metric = ConfusionMatrix(3)
    metric.update(PRED_3, TARGET_3)
    result = metric.as_dict(["ceiling", "floor", "wall"])
    assert json.loads(json.dumps(result, allow_nan=False)) == result
    assert list(result["iou"]) == ["ceiling", "floor", "wall"]
    assert result["iou"]["wall"] == pytest.approx(1 / 4, abs=1e-12)
    assert result["class_accuracy"]["ceiling"] == pytest.approx(3 / 4, abs=1e-12)
    assert result["overall_accuracy"] == pytest.approx(0.6, abs=1e-12)
    assert result["confusion_matrix"] == MATRIX_3
    assert ConfusionMatrix.from_matrix(result["confusion_matrix"]).matrix.tolist() == MATRIX_3
    with pytest.raises(ValueError, match="2 class names for a 3-class matrix"):
        metric.as_dict(["ceiling", "floor"])


def test_bad_input_says_what_is_wrong() -> None:
    metric = ConfusionMatrix(3)
    with pytest.raises(ValueError, match=r"pred has shape \(2, 3\) but target has shape \(2,\)"):
        metric.update(torch.zeros(2, 3, dtype=torch.int64), torch.zeros(2, dtype=torch.int64))
    with pytest.raises(TypeError, match="integer labels.*argmax"):
        metric.update(torch.rand(4), torch.zeros(4, dtype=torch.int64))
    with pytest.raises(TypeError, match="integer labels"):
        metric.update(np.zeros(4), np.zeros(4, dtype=np.int64))
    with pytest.raises(ValueError, match=r"target holds the label 3, outside \[0, 3\)"):
        metric.update([0, 1], [0, 3])
    with pytest.raises(ValueError, match=r"pred holds the label -1"):
        metric.update([-1, 1], [0, 1])
    assert metric.total == 0  # nothing half-counted
    with pytest.raises(ValueError, match="num_classes"):
        ConfusionMatrix(0)


def test_reduce_without_distributed_is_a_no_op_and_guards_double_counting() -> None:
    assert not dist.is_initialized()
    metric = ConfusionMatrix(3)
    metric.update(PRED_3, TARGET_3)
    assert metric.reduce_() is metric
    assert metric.matrix.tolist() == MATRIX_3
    with pytest.raises(RuntimeError, match="double-counts"):
        metric.reduce_()
    with pytest.raises(RuntimeError, match="already reduced"):
        metric.update(PRED_3, TARGET_3)
    metric.reset()
    assert metric.total == 0
    metric.update(PRED_3, TARGET_3)
    assert metric.matrix.tolist() == MATRIX_3
    parts = PartSegmentationIoU(PARTS, CATEGORIES)
    parts.update(PART_PRED, PART_TARGET, PART_CATEGORY)
    assert parts.reduce_().instance_miou == pytest.approx(INSTANCE_MIOU, abs=1e-12)
    with pytest.raises(RuntimeError, match="double-counts"):
        parts.reduce_()
    with pytest.raises(RuntimeError, match="already reduced"):
        parts.update(PART_PRED, PART_TARGET, PART_CATEGORY)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_counts_on_cuda_match_the_hand_count() -> None:
    # Under deterministic mode too (the trainer's reproducible runs): no op used
    # here may be one that torch refuses there.
    was_deterministic = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        metric = ConfusionMatrix(3, device="cuda")
        metric.update(torch.tensor(PRED_3, device="cuda"), np.array(TARGET_3))
        parts = PartSegmentationIoU(PARTS, CATEGORIES, device="cuda")
        parts.update(torch.tensor(PART_PRED, device="cuda"), PART_TARGET, PART_CATEGORY)
    finally:
        torch.use_deterministic_algorithms(was_deterministic)
    assert metric.matrix.device.type == "cuda"
    assert metric.matrix.tolist() == MATRIX_3
    assert metric.miou == pytest.approx(MIOU_3, abs=1e-12)
    assert parts.iou_sum.device.type == "cuda"
    assert parts.instance_miou == pytest.approx(INSTANCE_MIOU, abs=1e-12)
    assert parts.class_miou == pytest.approx(CLASS_MIOU, abs=1e-12)


# Part segmentation: three categories; "cup" has parts 0, 1; "lamp" 2, 3, 4; "bag" 5
# (no shapes of it are seen). Five shapes of four points, each counted on paper:
PARTS = [[0, 1], [2, 3, 4], [5]]
CATEGORIES = ["cup", "lamp", "bag"]
PART_TARGET = [
    [0, 0, 1, 1],  # A, cup: part 0 I 1 / U 2; part 1 I 2 / U 3          -> (1/2 + 2/3) / 2 = 7/12
    [0, 0, 0, 0],  # B, cup: part 0 I 4 / U 4; part 1 absent from both: 1 -> 1
    [2, 2, 3, 3],  # C, lamp: 1/2, 2/3, part 4 absent from both: 1      -> (1/2 + 2/3 + 1) / 3 = 13/18
    [2, 2, 2, 2],  # D, lamp: part 2 3/4, part 3 absent: 1, part 4 0/1  -> (3/4 + 1 + 0) / 3 = 7/12
    [1, 1, 1, 1],  # E, cup: part 0 0/4, part 1 0/4                    -> 0
]
PART_PRED = [
    [0, 1, 1, 1],
    [0, 0, 0, 0],
    [2, 3, 3, 3],
    [2, 2, 2, 4],
    [0, 0, 0, 0],
]
PART_CATEGORY = [0, 0, 1, 1, 0]
SHAPE_IOU = [7 / 12, 1, 13 / 18, 7 / 12, 0]
CUP_MIOU = (7 / 12 + 1 + 0) / 3  # 19/36
LAMP_MIOU = (13 / 18 + 7 / 12) / 2  # 47/72
INSTANCE_MIOU = (7 / 12 + 1 + 13 / 18 + 7 / 12 + 0) / 5  # 26/45
CLASS_MIOU = (CUP_MIOU + LAMP_MIOU) / 2  # 85/144: "bag" has no shapes, not averaged


def test_part_iou_matches_a_hand_count_with_absent_parts_scoring_one() -> None:
    metric = PartSegmentationIoU(PARTS, CATEGORIES)
    np.testing.assert_allclose(
        metric.shape_iou(PART_PRED, PART_TARGET, PART_CATEGORY).numpy(), SHAPE_IOU, rtol=0, atol=1e-12
    )
    metric.update(torch.tensor(PART_PRED), torch.tensor(PART_TARGET), torch.tensor(PART_CATEGORY))
    assert metric.instance_miou == pytest.approx(INSTANCE_MIOU, abs=1e-12)
    assert metric.class_miou == pytest.approx(CLASS_MIOU, abs=1e-12)
    assert metric.instance_miou != pytest.approx(metric.class_miou, abs=1e-3)
    per_category = metric.per_category
    assert per_category["cup"] == pytest.approx(CUP_MIOU, abs=1e-12)
    assert per_category["lamp"] == pytest.approx(LAMP_MIOU, abs=1e-12)
    assert math.isnan(per_category["bag"])
    assert metric.shapes == {"cup": 3, "lamp": 2, "bag": 0}
    result = metric.as_dict()
    assert json.loads(json.dumps(result, allow_nan=False)) == result
    assert result["per_category"]["bag"] is None
    assert result["class_miou"] == pytest.approx(CLASS_MIOU, abs=1e-12)


def test_part_iou_pools_over_batches_and_takes_numpy() -> None:
    metric = PartSegmentationIoU(PARTS, CATEGORIES)
    for start, stop in [(0, 2), (2, 3), (3, 5)]:
        metric.update(
            np.array(PART_PRED[start:stop], dtype=np.int32),
            np.array(PART_TARGET[start:stop], dtype=np.uint8),
            np.array(PART_CATEGORY[start:stop]),
        )
    assert metric.instance_miou == pytest.approx(INSTANCE_MIOU, abs=1e-12)
    assert metric.class_miou == pytest.approx(CLASS_MIOU, abs=1e-12)


def test_part_predicted_from_another_category_is_a_miss() -> None:
    # A cup, ground truth [0, 0, 1, 1], prediction [2, 0, 1, 1]: part 0 I 1 / U 2, part 1 I 2 / U 2.
    metric = PartSegmentationIoU(PARTS, CATEGORIES)
    metric.update([[2, 0, 1, 1]], [[0, 0, 1, 1]], [0])
    assert metric.instance_miou == pytest.approx((1 / 2 + 1) / 2, abs=1e-12)


def test_part_iou_ignores_padding_points() -> None:
    metric = PartSegmentationIoU(PARTS, CATEGORIES, ignore_index=-1)
    target = [row + [-1, -1] for row in PART_TARGET]
    pred = [row + [4, 0] for row in PART_PRED]
    metric.update(pred, target, PART_CATEGORY)
    assert metric.instance_miou == pytest.approx(INSTANCE_MIOU, abs=1e-12)


def test_part_iou_bad_input_says_what_is_wrong() -> None:
    metric = PartSegmentationIoU(PARTS, CATEGORIES)
    with pytest.raises(ValueError, match=r"shape 1 of the batch is a 'cup' but its ground truth holds part 3"):
        metric.update([[0, 0], [0, 0]], [[0, 1], [0, 3]], [0, 0])
    with pytest.raises(ValueError, match=r"category must have shape \(2,\)"):
        metric.update([[0, 0], [0, 0]], [[0, 1], [0, 1]], [0])
    with pytest.raises(ValueError, match=r"pred holds the label 6, outside \[0, 6\)"):
        metric.update([[6, 0]], [[0, 1]], [0])
    with pytest.raises(ValueError, match=r"\(B, N\)"):
        metric.update([0, 0], [0, 1], [0])
    assert metric.shapes == {"cup": 0, "lamp": 0, "bag": 0}
    with pytest.raises(ValueError, match="category 'lamp' lists a part twice"):
        PartSegmentationIoU([[0], [1, 1]], ["cup", "lamp"])
    with pytest.raises(ValueError, match="2 category names for 3 categories"):
        PartSegmentationIoU(PARTS, ["cup", "lamp"])


def test_format_table_prints_the_papers_layout() -> None:
    values = {"mIoU": 0.556, "OA": 0.8494, "ceiling": 0.92649, "sofa": float("nan")}
    table = format_table("Ours", values, ["mIoU", "OA", "ceiling", "sofa"])
    assert table == (
        "     | mIoU |   OA | ceiling | sofa\n"
        "-----+------+------+---------+-----\n"
        "Ours | 55.6 | 84.9 |    92.6 |    -"
    )
    assert format_table("run", {"a": 0.5}, ["a"], percent=False, decimals=3).splitlines()[2] == "run | 0.500"
    with pytest.raises(KeyError, match="no value for column"):
        format_table("Ours", values, ["mIoU", "floor"])


def test_table_values_feed_format_table() -> None:
    metric = ConfusionMatrix(3)
    metric.update(PRED_3, TARGET_3)
    table = format_table("Ours", metric.table_values(["ceiling", "floor", "wall"]), ["mIoU", "OA", "ceiling", "wall"])
    # mIoU 1.25 / 3 = 41.67 %, OA 60 %, IoU 50 % and 25 %.
    assert table.splitlines()[2] == "Ours | 41.7 | 60.0 |    50.0 | 25.0"
    parts = PartSegmentationIoU(PARTS, CATEGORIES)
    parts.update(PART_PRED, PART_TARGET, PART_CATEGORY)
    row = format_table("Ours", parts.table_values(), ["instance mIoU", "cup", "bag"]).splitlines()[2]
    # 26/45 = 57.78 %, 19/36 = 52.78 %
    assert row == "Ours |          57.8 | 52.8 |   -"


def test_write_results_writes_json_and_a_one_row_csv(tmp_path: Path) -> None:
    metric = ConfusionMatrix(3)
    metric.update(PRED_3, TARGET_3)
    results = {"checkpoint": "best.pt", "epoch": np.int64(12), **metric.as_dict(["ceiling", "floor", "wall"])}
    results["iou"]["wall"] = float("nan")  # an undefined value must not make invalid JSON
    json_path, csv_path = write_results(tmp_path / "best", results)
    assert (json_path, csv_path) == (tmp_path / "best.json", tmp_path / "best.csv")
    stored = json.loads(json_path.read_text())
    assert stored["epoch"] == 12 and stored["iou"]["wall"] is None
    assert stored["confusion_matrix"] == MATRIX_3
    table = pl.read_csv(csv_path)
    assert table.height == 1
    assert table["overall_accuracy"][0] == pytest.approx(0.6, abs=1e-12)
    assert table["iou/ceiling"][0] == pytest.approx(0.5, abs=1e-12)
    assert table["iou/wall"][0] is None
    assert table["checkpoint"][0] == "best.pt"
    assert "confusion_matrix" not in table.columns
    assert sorted(path.name for path in tmp_path.iterdir()) == ["best.csv", "best.json"]  # no temporaries left
    with pytest.raises(FileNotFoundError, match="does not exist"):
        write_results(tmp_path / "missing" / "best", results)
    with pytest.raises(TypeError, match="epoch is a set"):
        write_results(tmp_path / "bad", {"epoch": {1}})


# Distributed: two gloo processes each see half of the data; after reduce_ both hold
# the single-process result.


def _reduce_worker(rank: int, rendezvous: str, out: str) -> None:
    dist.init_process_group("gloo", init_method=f"file://{rendezvous}", rank=rank, world_size=2)
    try:
        halves = [(0, 4), (4, 10)]
        start, stop = halves[rank]
        confusion = ConfusionMatrix(3)
        confusion.update(PRED_3[start:stop], TARGET_3[start:stop])
        confusion.reduce_()
        shapes = [(0, 3), (3, 5)][rank]
        parts = PartSegmentationIoU(PARTS, CATEGORIES)
        parts.update(PART_PRED[shapes[0] : shapes[1]], PART_TARGET[shapes[0] : shapes[1]], PART_CATEGORY[shapes[0] : shapes[1]])
        parts.reduce_()
        Path(out, f"rank{rank}.json").write_text(
            json.dumps({"confusion": confusion.as_dict(), "parts": parts.as_dict()})
        )
    finally:
        dist.destroy_process_group()


@pytest.mark.slow  # two spawned interpreters importing torch: over ten seconds here
def test_reduce_over_two_gloo_processes_equals_one_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Spawned children import this module by the name pytest gave it: put its root
    # on the path they inherit, however pytest was started.
    depth = _reduce_worker.__module__.count(".")
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[depth]))
    assert _reduce_worker.__module__ != "__main__" and sys.modules[_reduce_worker.__module__]
    mp.spawn(  # type: ignore[attr-defined, no-untyped-call]  # torch leaves spawn untyped
        _reduce_worker, args=(str(tmp_path / "rendezvous"), str(tmp_path)), nprocs=2, join=True
    )

    single = ConfusionMatrix(3)
    single.update(PRED_3, TARGET_3)
    single_parts = PartSegmentationIoU(PARTS, CATEGORIES)
    single_parts.update(PART_PRED, PART_TARGET, PART_CATEGORY)
    for rank in range(2):
        result = json.loads((tmp_path / f"rank{rank}.json").read_text())
        assert result["confusion"]["confusion_matrix"] == MATRIX_3
        assert result["confusion"] == single.as_dict()
        assert result["parts"]["instance_miou"] == pytest.approx(INSTANCE_MIOU, abs=1e-12)
        assert result["parts"]["class_miou"] == pytest.approx(CLASS_MIOU, abs=1e-12)
        assert result["parts"]["shapes"] == single_parts.shapes
