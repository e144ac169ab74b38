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


def _run_record(predictor: Predictor, options: PredictOptions, color_by: str) -> dict[str, Any]:
    record = {k: v for k, v in asdict(options).items() if k not in ("progress", "probabilities", "batch_size")}
    return {"checkpoint": predictor.source, "color_by": color_by, **record}


def label_files(
    checkpoint: str | os.PathLike[str] | Predictor,
    inputs: Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    options: PredictOptions | None = None,
    color_by: outputs.ColorBy = "prediction",
    device: str = "auto",
    tile_size: float | None = None,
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
        progress: tqdm bars.
        report: called with one line per input (e.g. ``print``), or None.

    Returns:
        Each input's summary, in input order.
    """
    predictor = checkpoint if isinstance(checkpoint, Predictor) else Predictor.from_checkpoint(checkpoint, device)
    options = (options or PredictOptions(progress=progress)).for_predictor(predictor)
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
    run = _run_record(predictor, options, color_by)
    summaries = []
    for path, stem in zip(paths, stems):
        summary_path = stem.with_name(stem.name + ".summary.json")
        done = outputs.read_summary(summary_path)
        if done is not None and done.get("run") == run:
            summaries.append(done)
            if report:
                report(f"{path}: already labelled in {summary_path}, skipped")
            continue
        summary = label_one(predictor, path, stem, options, color_by=color_by, tile_size=tile_size, run=run)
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
) -> dict[str, Any]:
    """Labels one input and writes its outputs (summary last)."""
    if tile_size is not None:
        return label_file_tiled(predictor, path, stem, options, color_by=color_by, tile_size=tile_size, run=run)
    scene = read_input(path)
    truth = scene.arrays.labels
    if color_by != "prediction" and not outputs.labels_in_space(truth, predictor.num_classes):
        raise ValueError(f"{path}: --color-by {color_by} needs ground-truth labels in the network's classes; it has none")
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
        **outputs.summarize(labels, truth, predictor.class_names),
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
    """

    def __init__(self, path: Path, chunk_points: int = READ_CHUNK_POINTS) -> None:
        self.path, self.name, self.chunk_points = path, str(path), chunk_points
        with SceneReader(path) as reader:
            self.points = len(reader)
            first = reader.read_chunk(chunk_points)
        self.has_colour = first is not None and first.rgb is not None
        self.has_labels = first is not None and first.labels is not None

    def chunks(self, max_points: int) -> Iterator[Chunk]:
        # ``max_points`` is ignored: the reader's decisions follow its first
        # chunk, so the chunk size is fixed for the file (see above).
        del max_points
        with SceneReader(self.path) as reader:
            for chunk in reader.chunks(self.chunk_points):
                yield Chunk(
                    chunk.xyz,
                    chunk.rgb,
                    None if chunk.labels is None else chunk.labels.astype(np.int64),
                )


def open_source(path: Path) -> ChunkSource:
    """The input as a chunk source: a scan file streamed by ``SceneReader``; an
    S3DIS room (folder or ``.room``) read whole and served in chunks."""
    if path.is_file() and path.suffix != ".room":
        return SceneReaderSource(path)
    scene = read_input(path)
    return ArraySource(scene.original_xyz(), scene.arrays.rgb, scene.arrays.labels, str(path))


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
) -> dict[str, Any]:
    """:func:`label_one` tile by tile: memory bounded by a tile and a chunk; the
    labels go straight into the memory-mapped ``labels.npy``.

    Args:
        source: the input's chunks when the caller streams it itself (default:
            :func:`open_source`).
        las_copy: write the labelled copy of LAS/LAZ input.
    """
    source = source if source is not None else open_source(path)
    if color_by != "prediction" and not source.has_labels:
        raise ValueError(f"{path}: --color-by {color_by} needs ground-truth labels in the network's classes; it has none")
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
                count, result.predicted_counts, result.confusion, predictor.class_names, has_truth=source.has_labels
            ),
        }
        if color_by != "prediction" and summary.get("scores") is None:
            raise ValueError(f"{path}: --color-by {color_by} needs every label in the network's classes")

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
