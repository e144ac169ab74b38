"""Labelling files: each input read, labelled (whole, or tile by tile) and its
outputs written into one run folder that can be resumed (``contextnet3d predict``)."""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contextnet3d.inference import outputs
from contextnet3d.inference.predictor import Predictor
from contextnet3d.inference.scene import PredictOptions, SceneArrays, predict_scene, scene_arrays
from contextnet3d.inference.tiles import ArraySource, Chunk, ChunkSource, predict_tiled, scene_bounds
from contextnet3d.inference.truth import LabelMap, truth_rule
from contextnet3d.io import write_atomically
from contextnet3d.s3dis import load_room, read_room_file
from contextnet3d.scenes import SceneReader, read_scene, write_las_with_labels

#: Suffixes of LAS input, whose labelled copy is written back in its own format.
LAS_SUFFIXES = (".las", ".laz")
#: Points per chunk when streaming a scan: the chunk ``read_scene`` decodes a
#: LAS file in, whose first one fixes the file's colour and label decisions.
READ_CHUNK_POINTS = 1 << 20


@dataclass(frozen=True, eq=False)
class InputScene:
    """An input file read for inference.

    Attributes:
        path: the file or folder.
        arrays: its points as inference reads them.
        offset: float64 (3,): original coordinates = xyz + offset.
    """

    path: Path
    arrays: SceneArrays
    offset: npt.NDArray[np.float64]

    def original_xyz(self) -> npt.NDArray[np.float64]:
        xyz = self.arrays.xyz.astype(np.float64)
        xyz[:, :2] = self.arrays.xy64
        return xyz + self.offset


def read_input(path: str | os.PathLike[str]) -> InputScene:
    """Reads a scene: an S3DIS room folder, a collected ``.room`` file, or any
    scan :func:`contextnet3d.scenes.read_scene` reads (PLY, LAS/LAZ, PCD,
    ``.npy``, text).

    Raises:
        FileNotFoundError: no such input.
        ValueError: a format that cannot be read, naming the file.
        contextnet3d.DataFormatError: a truncated or malformed file.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"input {path} not found")
    if path.is_dir() and (path / "Annotations").is_dir():
        room = load_room(path)
        return InputScene(path, scene_arrays(room, str(path)), np.asarray(room.offset, np.float64))
    if path.suffix == ".room":
        room = read_room_file(path)
        return InputScene(path, scene_arrays(room, str(path)), np.asarray(room.offset, np.float64))
    scene = read_scene(path)
    return InputScene(path, scene_arrays(scene, str(path)), np.asarray(scene.offset, np.float64))


def is_room_input(path: Path) -> bool:
    """An S3DIS room: a folder with ``Annotations/`` or a collected ``.room`` file."""
    return path.suffix == ".room" or (path.is_dir() and (path / "Annotations").is_dir())


def input_truth(
    path: Path, labels: npt.ArrayLike | None, class_names: list[str], label_map: LabelMap | None
) -> tuple[npt.NDArray[np.int64] | None, str | None]:
    """``(truth, note)`` of an input's labels (:func:`contextnet3d.inference.truth.truth_rule`):
    the network's class per point (-1: not scored), or None; the note is None
    for an input without labels."""
    if labels is None:
        return None, None
    rule, note = truth_rule(is_room_input(path), class_names, label_map)
    return (None if rule is None else rule.apply(labels)), note


def check_color_by(path: Path, color_by: str, truth_available: bool, note: str | None) -> None:
    if color_by != "prediction" and not truth_available:
        raise ValueError(
            f"{path}: --color-by {color_by} needs ground truth in the network's classes; "
            + (note or "the input has no labels")
        )


def output_stem(out_dir: Path, path: Path) -> Path:
    """``OUT/<name>``: the input's name without its suffix; an S3DIS room
    (folder or ``.room``) inside ``Area_N`` is ``Area_N_<room>``, since every
    area has its ``office_1``."""
    name = path.name
    if path.parent.name.startswith("Area_") and (path.suffix == ".room" or (path / "Annotations").is_dir()):
        name = f"{path.parent.name}_{name}"
    for suffix in (".npy", ".room", *LAS_SUFFIXES, ".ply", ".pcd", ".txt", ".xyz"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
            break
    return out_dir / name


def _run_record(predictor: Predictor, options: PredictOptions, color_by: str, label_map: LabelMap | None) -> dict[str, Any]:
    record = {k: v for k, v in asdict(options).items() if k not in ("progress", "probabilities", "batch_size")}
    label_source = None if label_map is None else label_map.source
    return {"checkpoint": predictor.source, "color_by": color_by, "label_map": label_source, **record}


def label_files(
    checkpoint: str | os.PathLike[str] | Predictor,
    inputs: Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    options: PredictOptions | None = None,
    color_by: outputs.ColorBy = "prediction",
    device: str = "auto",
    tile_size: float | None = None,
    label_map: LabelMap | str | os.PathLike[str] | None = None,
    progress: bool = False,
    report: Any = None,
) -> list[dict[str, Any]]:
    """Labels every point of each input and writes its outputs into ``out_dir``.

    An input whose ``<name>.summary.json`` already records the same checkpoint
    and options is skipped (a rerun resumes); the others are (re)written.

    Args:
        checkpoint: a checkpoint file, a run folder, or a loaded :class:`Predictor`.
        inputs: scene files or folders; two with the same name are refused.
        out_dir: the run folder (created).
        options: covering, batching and seed.
        color_by: the PLY's colours: ``prediction``, ``truth`` or ``error``.
        device: ``auto``, ``cpu``, ``cuda``, ``cuda:K``.
        tile_size: label tile by tile with tiles of this side in metres
            (scans larger than memory); None labels each input whole.
        label_map: how scan files' labels map to the network's classes
            (:class:`contextnet3d.inference.truth.LabelMap`, ``identity`` or a map
            file); without one only S3DIS rooms are scored.
        progress: tqdm bars.
        report: called with one line per input (e.g. ``print``), or None.

    Returns:
        Each input's summary, in input order.
    """
    predictor = checkpoint if isinstance(checkpoint, Predictor) else Predictor.from_checkpoint(checkpoint, device)
    options = (options or PredictOptions(progress=progress)).for_predictor(predictor)
    if not isinstance(label_map, LabelMap):
        label_map = LabelMap.from_option(label_map, predictor.class_names)
    out_dir = Path(out_dir)
    paths = [Path(p) for p in inputs]
    stems = [output_stem(out_dir, p) for p in paths]
    seen: dict[Path, Path] = {}
    for path, stem in zip(paths, stems):
        if stem in seen:
            raise ValueError(f"inputs {seen[stem]} and {path} would both write {stem.name}.*; label them into different --out folders")
        seen[stem] = path
        if not path.exists():
            raise FileNotFoundError(f"input {path} not found")
    out_dir.mkdir(parents=True, exist_ok=True)
    run = _run_record(predictor, options, color_by, label_map)
    summaries = []
    for path, stem in zip(paths, stems):
        summary_path = stem.with_name(stem.name + ".summary.json")
        done = outputs.read_summary(summary_path)
        if done is not None and done.get("run") == run:
            summaries.append(done)
            if report:
                report(f"{path}: already labelled in {summary_path}, skipped")
            continue
        summary = label_one(
            predictor, path, stem, options, color_by=color_by, tile_size=tile_size, run=run, label_map=label_map
        )  # fmt: skip
        summaries.append(summary)
        if report:
            scores = summary.get("scores")
            extra = f", OA {scores['overall_accuracy']:.4f}, mIoU {scores['miou']:.4f}" if scores else ""
            report(f"{path}: {summary['points']} points labelled{extra} -> {stem}.*")
    return summaries


def label_one(
    predictor: Predictor,
    path: Path,
    stem: Path,
    options: PredictOptions,
    *,
    color_by: outputs.ColorBy,
    tile_size: float | None,
    run: dict[str, Any],
    label_map: LabelMap | None = None,
) -> dict[str, Any]:
    """Labels one input and writes its outputs (summary last)."""
    if tile_size is not None:
        return label_file_tiled(
            predictor, path, stem, options, color_by=color_by, tile_size=tile_size, run=run, label_map=label_map
        )  # fmt: skip
    scene = read_input(path)
    truth, note = input_truth(path, scene.arrays.labels, predictor.class_names, label_map)
    check_color_by(path, color_by, truth is not None, note)
    predictor.check_input(str(path), has_colour=scene.arrays.rgb is not None)
    prediction = predict_scene(predictor, scene.arrays, options)
    labels = prediction.labels
    outputs.write_labels(stem.with_name(stem.name + ".labels.npy"), labels)
    rgb = outputs.colours(labels, truth, predictor.num_classes, color_by)
    outputs.write_ply(stem.with_name(stem.name + ".ply"), scene.original_xyz(), rgb, labels)
    write_las_copy(path, stem, labels)
    summary = {
        "input": str(path),
        "run": run,
        "blocks": prediction.num_blocks,
        "passes": prediction.num_passes,
        **outputs.summarize(labels, truth, predictor.class_names, truth_note=note),
    }
    outputs.write_summary(stem.with_name(stem.name + ".summary.json"), summary)
    return summary


def write_las_copy(path: Path, stem: Path, labels: npt.NDArray[np.int64]) -> None:
    """For LAS/LAZ input, the input with its classification set to ``labels``."""
    suffix = path.suffix.lower()
    if suffix not in LAS_SUFFIXES:
        return
    target = stem.with_name(stem.name + suffix)
    write_atomically(target, lambda p: write_las_with_labels(path, p, labels))


class SceneReaderSource:
    """A scan streamed from its file by :class:`contextnet3d.scenes.SceneReader`:
    float64 ``xyz`` in the scan's own coordinates, chunk by chunk in file order.

    The LAS reader decides from its first chunk whether the colour is 16-bit and
    whether the classification is a label (not all 0), and keeps that for the
    file; every reading here uses the same chunk size as ``read_scene`` (unless
    told otherwise), so a tiled run reads the points exactly as an untiled one.

    Args:
        path: the scan.
        chunk_points: the points of every chunk read, whatever a caller asks.
        truth: the map from the file's label codes to the network's classes;
            None: the labels are not ground truth (the chunks carry none).
    """

    def __init__(self, path: Path, chunk_points: int = READ_CHUNK_POINTS, truth: LabelMap | None = None) -> None:
        self.path, self.name, self.chunk_points, self.truth = path, str(path), chunk_points, truth
        with SceneReader(path) as reader:
            self.points = len(reader)
            first = reader.read_chunk(chunk_points)
        self.has_colour = first is not None and first.rgb is not None
        self.file_has_labels = first is not None and first.labels is not None
        self.has_labels = self.file_has_labels and truth is not None

    def chunks(self, max_points: int) -> Iterator[Chunk]:
        # ``max_points`` is ignored: the reader's decisions follow its first
        # chunk, so the chunk size is fixed for the file (see above).
        del max_points
        with SceneReader(self.path) as reader:
            for chunk in reader.chunks(self.chunk_points):
                truth = None if chunk.labels is None or self.truth is None else self.truth.apply(chunk.labels)
                yield Chunk(chunk.xyz, chunk.rgb, truth)


def open_source(path: Path, class_names: list[str], label_map: LabelMap | None) -> tuple[ChunkSource, str | None]:
    """The input as a chunk source whose labels are ground truth in the network's
    classes (:func:`input_truth`), and the truth's note: a scan file streamed by
    ``SceneReader``; an S3DIS room (folder or ``.room``) read whole and served in
    chunks."""
    note: str | None
    if path.is_file() and path.suffix != ".room":
        rule, note = truth_rule(False, class_names, label_map)
        source = SceneReaderSource(path, truth=rule)
        return source, note if source.file_has_labels else None
    scene = read_input(path)
    truth, note = input_truth(path, scene.arrays.labels, class_names, label_map)
    return ArraySource(scene.original_xyz(), scene.arrays.rgb, truth, str(path)), note


def label_file_tiled(
    predictor: Predictor,
    path: Path,
    stem: Path,
    options: PredictOptions,
    *,
    color_by: outputs.ColorBy,
    tile_size: float,
    run: dict[str, Any],
    chunk_points: int = 1 << 20,
    source: ChunkSource | None = None,
    las_copy: bool = True,
    label_map: LabelMap | None = None,
) -> dict[str, Any]:
    """:func:`label_one` tile by tile: memory bounded by a tile and a chunk; the
    labels go straight into the memory-mapped ``labels.npy``.

    Args:
        source: the input's chunks when the caller streams it itself (default:
            :func:`open_source`); its labels are taken as ground truth in the
            network's classes.
        las_copy: write the labelled copy of LAS/LAZ input.
        label_map: the map of scan files' labels (see :func:`label_files`).
    """
    note: str | None
    if source is None:
        source, note = open_source(path, predictor.class_names, label_map)
    else:
        note = "the source's labels" if source.has_labels else None
    check_color_by(path, color_by, source.has_labels, note)
    predictor.check_input(str(path), has_colour=source.has_colour)
    bounds = scene_bounds(source, chunk_points)
    count = bounds[2]
    labels_path = stem.with_name(stem.name + ".labels.npy")
    temporary = labels_path.with_name(f".{labels_path.name}.tmp-{os.getpid()}")
    try:
        labels = np.lib.format.open_memmap(temporary, mode="w+", dtype=np.int64, shape=(count,))
        result = predict_tiled(
            predictor, source, options, tile_size=tile_size, work_dir=stem.with_name(f".{stem.name}.tiles"),
            labels_out=labels, chunk_points=chunk_points, bounds=bounds,
        )  # fmt: skip
        labels.flush()
        summary = {
            "input": str(path),
            "run": run,
            "tiles": result.tiles,
            "blocks": result.blocks,
            "passes": result.passes,
            **outputs.summary_from_counts(
                count, result.predicted_counts, result.confusion, predictor.class_names, truth_note=note
            ),
        }

        def ply_chunks() -> Any:
            start = 0
            for chunk in source.chunks(chunk_points):
                predicted = np.asarray(labels[start : start + len(chunk.xyz)])
                start += len(chunk.xyz)
                yield chunk.xyz, outputs.colours(predicted, chunk.labels, predictor.num_classes, color_by), predicted

        outputs.write_ply_chunks(stem.with_name(stem.name + ".ply"), count, ply_chunks())
        if las_copy:
            write_las_copy(path, stem, labels)
        del labels
        os.replace(temporary, labels_path)
    finally:
        temporary.unlink(missing_ok=True)
    outputs.write_summary(stem.with_name(stem.name + ".summary.json"), summary)
    return summary
