"""The demo's stages: synthetic areas -> blocks (the Rust preparation) -> a
3DContextNet and the PointNet baseline trained on the same blocks for the same
wall-clock budget -> every point of the held-out area labelled -> scores,
pictures, PLYs and the report.

Output folder::

    OUT/raw/                 the synthetic S3DIS tree (Area_N/<room>/Annotations/...)
    OUT/blocks/              the prepared blocks (manifest.parquet, Area_N/<room>.blocks)
    OUT/runs/<model>/        each training run (config.yaml, metrics.jsonl, checkpoints/...)
    OUT/predictions/<model>/ Area_N_<room>.ply: every held-out point with its class
    OUT/figures/             PNGs: rooms (truth beside each model), legend, curves
    OUT/report.json          the numbers
    OUT/report.html          one page with the tables and the pictures

Every stage resumes: a rerun with the same settings reuses the synthetic tree and
the blocks, and continues a training run from its last checkpoint.
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from contextnet3d.io import write_atomically
from contextnet3d.s3dis.room import CLASSES

#: The held-out area: Areas 1 and 2 train, Area 3 is labelled.
TRAIN_AREAS = (1, 2)
TEST_AREA = 3


@dataclass(frozen=True)
class ModelSpec:
    """One network of the comparison: a ``build_model`` name and its options."""

    label: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)
    #: The run's and the predictions' folder name; the ``build_model`` name when
    #: empty. Two specs of one preset (the ablation rows) need their own folders.
    run_name: str = ""

    @property
    def folder(self) -> str:
        return self.run_name or self.name


#: 3DContextNet at CPU size: the tiny_semseg preset (receptive fields 4-16-64,
#: narrow widths). Twice its widths scored lower in the same budget (fewer steps;
#: docs/demo.md).
CONTEXTNET = ModelSpec("3DContextNet", "tiny_semseg")
#: PointNet (vanilla, no T-Nets) at CPU size: its layers, narrower.
POINTNET = ModelSpec(
    "PointNet",
    "pointnet_semseg",
    {"point_widths": [32, 32, 32, 64, 256], "global_widths": [128, 64], "seg_widths": [128, 64]},
)


@dataclass(frozen=True)
class Recipe:
    """What both models are trained with (the same for both).

    Attributes:
        num_point: points per block.
        block_size, stride: the grid blocks (metres).
        batch_size: blocks per step.
        lr, lr_min, warmup_steps: Adam with a linear warm-up then a cosine to lr_min
            over the steps the budget allows.
        dropout: the dropout of both networks' fully connected layers. 0: the papers'
            0.5 (3DContextNet) and 0.3 (PointNet) are for hundreds of epochs; in a budget
            of minutes they held 3DContextNet's loss up (docs/demo.md, the recipe runs).
        class_weights: the loss's class weights (``inverse_sqrt_frequency`` or ``none``).
        rotate: random rotation about z in training (``z`` or ``none``).
        evaluations: validations on the held-out blocks during training (the curves).
    """

    num_point: int = 1024
    block_size: float = 1.0
    stride: float = 0.5
    batch_size: int = 16
    lr: float = 0.003
    lr_min: float = 1e-4
    warmup_steps: int = 15
    dropout: float = 0.0
    class_weights: str = "inverse_sqrt_frequency"
    rotate: str = "z"
    evaluations: int = 4


@dataclass
class DemoSettings:
    """One demo run.

    Attributes:
        out: the output folder.
        budget_s: training seconds per model (the same for both).
        steps: train each model exactly this many steps instead, however long
            they take (the longer study's footing: a step count is the same on
            a busy machine as on an idle one); None: the steps ``budget_s`` allows.
        rooms_per_area: synthetic rooms in each area. 8: with 4 (8 training rooms)
            3DContextNet's held-out block mIoU peaked after about 1,900 steps and fell
            while its training loss went on down; twice the rooms cost seconds to
            generate and kept it rising (docs/demo.md).
        density: synthetic points per square metre of building surface.
        seed: the data's and the runs' seed.
        quick: the test suite's short run (small data, a short budget).
        progress: tqdm bars.
        recipe: the training recipe.
        models: the networks compared (3DContextNet first).
    """

    out: Path
    budget_s: float = 240.0
    steps: int | None = None
    rooms_per_area: int = 8
    density: float = 600.0
    seed: int = 0
    quick: bool = False
    progress: bool = True
    recipe: Recipe = field(default_factory=Recipe)
    models: tuple[ModelSpec, ...] = (CONTEXTNET, POINTNET)

    @classmethod
    def quick_run(cls, out: Path, **changes: Any) -> DemoSettings:
        """The suite's run: two rooms an area at a low density, 10 s per model."""
        values: dict[str, Any] = {
            "budget_s": 10.0, "rooms_per_area": 2, "density": 200.0, "quick": True,
            "recipe": Recipe(evaluations=1),
        }  # fmt: skip
        values.update(changes)
        return cls(out=out, **values)


def machine() -> dict[str, Any]:
    """The CPU and software the run measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "load_average_1m": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


class Stopwatch:
    """Seconds per stage, in the order they ran."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def run(self, name: str, work: Callable[[], Any]) -> Any:
        started = time.perf_counter()
        try:
            return work()
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - started


# -- stages ---------------------------------------------------------------------


def generate(settings: DemoSettings) -> Path:
    """The synthetic tree, reused when a previous run wrote it with the same settings."""
    from contextnet3d.synthetic import write_synthetic_s3dis

    raw = settings.out / "raw"
    stamp = raw / "synthetic.json"
    wanted = {
        "areas": [*TRAIN_AREAS, TEST_AREA], "rooms_per_area": settings.rooms_per_area,
        "seed": settings.seed, "density": settings.density,
    }  # fmt: skip
    if stamp.is_file() and json.loads(stamp.read_text()) == wanted:
        return raw
    write_synthetic_s3dis(
        raw, areas=wanted["areas"], rooms_per_area=settings.rooms_per_area, seed=settings.seed,
        density=settings.density, progress=settings.progress,
    )  # fmt: skip
    write_atomically(stamp, lambda p: p.write_text(json.dumps(wanted)))
    return raw


def prepare_blocks(settings: DemoSettings, raw: Path) -> Path:
    """Grid blocks of every area through the Rust preparation (``prepare s3dis``)."""
    from contextnet3d.blocks import BlockOptions
    from contextnet3d.s3dis import prepare

    r = settings.recipe
    blocks = settings.out / "blocks"
    options = BlockOptions(block_size=r.block_size, stride=r.stride, num_point=r.num_point, features="centered", seed=settings.seed)
    prepare(raw, blocks, options, progress=settings.progress)
    return blocks


def _config(settings: DemoSettings, spec: ModelSpec, max_steps: int, eval_every: int) -> Any:
    from omegaconf import OmegaConf

    from contextnet3d.train.config import TrainConfig

    r = settings.recipe
    values = {
        "task": "semseg",
        "data": {"num_points": r.num_point, "test_area": TEST_AREA, "channels": "pointnet9", "blocks": "grid", "workers": 0},
        "model": {"name": spec.name, "options": {**spec.options, "dropout": r.dropout}},
        "optim": {
            "batch_size": r.batch_size, "epochs": 100_000, "lr": r.lr, "lr_min": r.lr_min,
            "schedule": "cosine", "warmup_steps": r.warmup_steps, "class_weights": r.class_weights,
        },
        "augment": {"rotate": r.rotate},
        "run": {
            "seed": settings.seed, "device": "cpu", "precision": "fp32", "log_every": 10,
            "eval_every": eval_every, "max_steps": max_steps,
            "max_seconds": settings.budget_s if settings.steps is None else 0.0,
        },
    }  # fmt: skip
    merged = OmegaConf.merge(OmegaConf.structured(TrainConfig), OmegaConf.create(values))
    config = OmegaConf.to_object(merged)
    assert isinstance(config, TrainConfig)
    return config


def calibrate(settings: DemoSettings, spec: ModelSpec, blocks: Path) -> tuple[float, int]:
    """(seconds per training step, torch threads) of ``spec`` on this machine: a few
    steps of a throw-away copy of the network with one thread and with every core,
    the faster kept. On a busy machine one thread can be several times faster than
    two (the other thread waits for a core at every operation), so this is measured,
    not assumed."""
    from contextnet3d.train.tasks import make_task

    config = _config(settings, spec, max_steps=1, eval_every=1)
    task = make_task(config, blocks)
    torch.manual_seed(settings.seed)
    model = task.build_model()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    r = settings.recipe
    x = torch.randn(r.batch_size, r.num_point, 9)
    y = torch.randint(0, len(CLASSES), (r.batch_size, r.num_point))

    def step() -> float:
        started = time.perf_counter()
        loss = torch.nn.functional.cross_entropy(model(x).reshape(-1, len(CLASSES)), y.reshape(-1))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        return time.perf_counter() - started

    cores = os.cpu_count() or 1
    best: tuple[float, int] | None = None
    for threads in sorted({1, cores}):
        torch.set_num_threads(threads)
        warm = step()
        if best is not None and warm > 3 * best[0]:
            continue  # clearly slower: not worth timing further
        seconds = float(np.median([step() for _ in range(2)]))
        if best is None or seconds < best[0]:
            best = (seconds, threads)
    assert best is not None
    torch.set_num_threads(best[1])
    return best


def train(settings: DemoSettings, spec: ModelSpec, blocks: Path, *, report: Callable[[str], None]) -> dict[str, Any]:
    """Trains one model for the budget; resumes a run folder that holds one.

    The cosine schedule spans the steps the budget allows at the measured step time;
    ``run.max_seconds`` stops the run at the budget whatever the estimate.
    """
    from contextnet3d.s3dis.dataset import S3DISBlocks
    from contextnet3d.train.config import load_config
    from contextnet3d.train.loop import Trainer

    run_dir = settings.out / "runs" / spec.folder
    if (run_dir / "results.json").is_file() and (run_dir / "config.yaml").is_file():
        config = load_config(run_dir / "config.yaml")
        # A finished run: its last checkpoint is the trained model.
        trainer = Trainer(config, blocks, run_dir, resume=True, progress=settings.progress)
        step_time, threads = calibrate(settings, spec, blocks)  # the thread count for labelling
    else:
        resume = (run_dir / "checkpoints" / "last.pt").is_file()
        if resume:
            config = load_config(run_dir / "config.yaml")
            step_time, threads = calibrate(settings, spec, blocks)  # the budget is the config's
        else:
            step_time, threads = calibrate(settings, spec, blocks)
            if settings.steps is not None:
                max_steps = settings.steps
            else:
                max_steps = max(settings.recipe.warmup_steps + 1, int(settings.budget_s / step_time))
            train_blocks = len(S3DISBlocks(blocks, TRAIN_AREAS))
            steps_per_epoch = max(1, train_blocks // settings.recipe.batch_size)
            epochs = max(1, max_steps // steps_per_epoch)
            config = _config(settings, spec, max_steps, eval_every=max(1, epochs // settings.recipe.evaluations))
        trainer = Trainer(config, blocks, run_dir, resume=resume, progress=settings.progress, report=report)
        trainer.fit()
    p = trainer.position
    return {
        "model": trainer.model,
        "label": spec.label,
        "name": spec.name,
        "folder": spec.folder,
        "options": spec.options,
        "parameters": sum(t.numel() for t in trainer.model.parameters()),
        "steps": p.step,
        "planned_steps": config.run.max_steps,
        "train_seconds": p.train_seconds,
        "estimated_step_seconds": step_time,
        "threads": threads,
        "history": p.history,
        "run_dir": run_dir,
    }


def label_test_area(
    settings: DemoSettings, raw: Path, trained: list[dict[str, Any]]
) -> tuple[list[Any], dict[str, list[np.ndarray]]]:
    """Every point of the held-out rooms labelled by each model with the project's
    whole-scene inference (``contextnet3d.inference.predict_scene``): the room
    covered by the training grid's overlapping blocks (its stride), each block's
    points fed in passes of ``num_point``, so every point is labelled in about
    four passes whose probabilities are averaged. Returns (rooms, label ->
    predictions per room)."""
    from tqdm.auto import tqdm

    from contextnet3d.inference import PredictOptions, Predictor, predict_scene
    from contextnet3d.s3dis import load_room

    rooms = [load_room(path) for path in sorted((raw / f"Area_{TEST_AREA}").iterdir()) if path.is_dir()]
    predictions: dict[str, list[np.ndarray]] = {t["label"]: [] for t in trained}
    r = settings.recipe
    # Overlapping blocks, as `contextnet3d predict` labels by default: a point near a
    # block's edge is also seen nearer the middle of a neighbour (0.46 -> 0.50 mIoU
    # for the same network against one pass at stride = block size; docs/demo.md).
    options = PredictOptions(
        block_size=r.block_size, stride=r.stride, batch_size=r.batch_size, seed=settings.seed,
        features="centered", probabilities=False,
    )  # fmt: skip
    jobs = [(t, room) for t in trained for room in rooms]
    for t, room in tqdm(jobs, desc="label held-out rooms", unit="room", disable=not settings.progress):
        torch.set_num_threads(t["threads"])
        predictor = Predictor.from_model(
            t["model"], channels="pointnet9", num_point=r.num_point, class_names=list(CLASSES), device="cpu"
        )
        predictions[t["label"]].append(predict_scene(predictor, room, options).labels.astype(np.uint8))
    return rooms, predictions


def scores(rooms: list[Any], labels: list[np.ndarray]) -> dict[str, Any]:
    """mIoU, overall accuracy and per-class IoU over every point of the rooms."""
    from contextnet3d.metrics import ConfusionMatrix
    from contextnet3d.train.tasks import json_number

    metric = ConfusionMatrix(len(CLASSES))
    for room, predicted in zip(rooms, labels):
        metric.update(torch.from_numpy(predicted.astype(np.int64)), torch.from_numpy(room.label.astype(np.int64)))
    return {
        "miou": json_number(metric.miou),
        "overall_accuracy": json_number(metric.overall_accuracy),
        "mean_class_accuracy": json_number(metric.mean_class_accuracy),
        "per_class_iou": {name: json_number(v) for name, v in zip(CLASSES, metric.iou)},
        "confusion": metric.matrix.tolist(),
    }


def curve(run_dir: Path) -> dict[str, list[list[float]]]:
    """A run's training curve from its TensorBoard events: ``loss`` (every
    ``run.log_every`` steps) and ``miou`` (each validation on the held-out blocks),
    as [wall seconds since the run started, step, value] rows."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run_dir / "tensorboard"), size_guidance={"scalars": 0})
    events.Reload()
    start = events.FirstEventTimestamp()
    tags = events.Tags()["scalars"]
    return {
        key: [[e.wall_time - start, e.step, e.value] for e in events.Scalars(tag)] if tag in tags else []
        for key, tag in (("loss", "train/loss"), ("miou", "val/miou"))
    }


def class_shares(rooms: list[Any]) -> dict[str, float]:
    counts = np.bincount(np.concatenate([room.label for room in rooms]), minlength=len(CLASSES))
    return {name: float(c) / float(counts.sum()) for name, c in zip(CLASSES, counts)}


def run_demo(settings: DemoSettings, *, report: Callable[[str], None] = print) -> dict[str, Any]:
    """All stages; returns the report's dict (also written to ``OUT/report.json``).

    Args:
        settings: the run.
        report: called with one line per stage and epoch (e.g. ``print``).
    """
    from contextnet3d.demo.export import write_ply
    from contextnet3d.demo.report import write_html, write_figures

    started = time.perf_counter()
    out = settings.out
    out.mkdir(parents=True, exist_ok=True)
    watch = Stopwatch()
    report(f"1/5 synthetic areas {[*TRAIN_AREAS, TEST_AREA]} ({settings.rooms_per_area} rooms each) -> {out / 'raw'}")
    raw = watch.run("generate", lambda: generate(settings))
    report(f"2/5 blocks (Rust preparation, {settings.recipe.num_point} points, stride {settings.recipe.stride} m) -> {out / 'blocks'}")
    blocks = watch.run("prepare", lambda: prepare_blocks(settings, raw))
    trained = []
    for k, spec in enumerate(settings.models):
        length = f"{settings.budget_s:.0f} s" if settings.steps is None else f"{settings.steps} steps"
        report(f"3/5 training {spec.label} ({spec.name}) for {length}")
        trained.append(watch.run(f"train_{spec.name}", lambda spec=spec: train(settings, spec, blocks, report=report)))
        t = trained[-1]
        report(f"    {t['label']}: {t['steps']} steps in {t['train_seconds']:.0f} s, {t['parameters']:,} parameters")
    report(f"4/5 labelling every point of Area_{TEST_AREA}")
    rooms, predictions = watch.run("label", lambda: label_test_area(settings, raw, trained))
    results = {label: scores(rooms, labels) for label, labels in predictions.items()}

    def artefacts() -> dict[str, Any]:
        files: dict[str, Any] = {"ply": {}}
        for t in trained:
            folder = out / "predictions" / t["folder"]
            folder.mkdir(parents=True, exist_ok=True)
            files["ply"][t["label"]] = []
            for room, labels in zip(rooms, predictions[t["label"]]):
                path = folder / f"{room.area}_{room.name}.ply"
                write_ply(path, room, labels)
                files["ply"][t["label"]].append(str(path.relative_to(out)))
        files["figures"] = write_figures(out / "figures", rooms, predictions, trained)
        return files

    report("5/5 report: tables, pictures, PLY predictions")
    files = watch.run("report", artefacts)
    first, second = (t["label"] for t in trained[:2])
    shares = class_shares(rooms)
    summary: dict[str, Any] = {
        "contextnet_miou": results[first]["miou"],
        "pointnet_miou": results[second]["miou"],
        "miou": {label: r["miou"] for label, r in results.items()},
        "overall_accuracy": {label: r["overall_accuracy"] for label, r in results.items()},
        "mean_class_accuracy": {label: r["mean_class_accuracy"] for label, r in results.items()},
        "per_class_iou": {label: r["per_class_iou"] for label, r in results.items()},
        "confusion": {label: r["confusion"] for label, r in results.items()},
        "test_area": f"Area_{TEST_AREA}",
        "test_rooms": [room.name for room in rooms],
        "test_points": int(sum(len(room) for room in rooms)),
        "class_share": shares,
        "bar": {
            "miou": 0.5,
            "every_class_at_least_0_5_percent": bool(min(shares.values()) >= 0.005),
            "passed": bool(results[first]["miou"] is not None and results[first]["miou"] >= 0.5),
        },
        "models": {
            t["label"]: {
                "name": t["name"], "options": t["options"], "parameters": t["parameters"], "steps": t["steps"],
                "planned_steps": t["planned_steps"], "train_seconds": t["train_seconds"],
                "estimated_step_seconds": t["estimated_step_seconds"], "torch_threads": t["threads"],
                "curve": curve(t["run_dir"]),
            }  # fmt: skip
            for t in trained
        },
        "recipe": asdict(settings.recipe),
        "budget_s": settings.budget_s,
        "steps": settings.steps,
        "quick": settings.quick,
        "seed": settings.seed,
        "machine": machine(),
        "artefacts": files,
    }
    watch.seconds["total"] = time.perf_counter() - started
    summary["timings_s"] = dict(watch.seconds)
    write_atomically(out / "report.json", lambda p: p.write_text(json.dumps(summary, indent=2)))
    write_html(out / "report.html", summary)
    summary["timings_s"]["total"] = time.perf_counter() - started
    write_atomically(out / "report.json", lambda p: p.write_text(json.dumps(summary, indent=2)))
    return summary
