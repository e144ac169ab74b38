"""Training configuration: typed dataclasses, loaded from YAML with ``key=value``
overrides (OmegaConf structured configs, which check every key and type against
the dataclasses and name the offending key).

A run's resolved config is written to ``RUN/config.yaml``; loading that file gives
the same run again. The shipped configs (``paper_*``, ``tiny_*``) live beside this
module in ``configs/``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

CONFIGS = Path(__file__).with_name("configs")

#: The task decides the dataset, the loss and the metrics.
TASKS = ("cls", "partseg", "semseg")
DATASET_OF_TASK = {"cls": "modelnet40", "partseg": "shapenet_part", "semseg": "s3dis"}
#: S3DIS channel sets: the paper's XYZ row, XYZ-RGB, and PointNet's 9 channels.
S3DIS_CHANNELS = {"xyz": 3, "xyzrgb": 6, "pointnet9": 9}


class ConfigError(ValueError):
    """A config file or ``--set`` override that does not fit the schema."""


def _choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{name} must be one of {list(choices)}, got {value!r}")


def _positive(name: str, value: float, *, zero: bool = False) -> None:
    if value < 0 or (value == 0 and not zero):
        raise ConfigError(f"{name} must be {'>= 0' if zero else '> 0'}, got {value}")


@dataclass
class DataConfig:
    """What the network is fed.

    Attributes:
        num_points: points per sample (a power of two): 1024 ModelNet40, 2048
            ShapeNet part, 4096 S3DIS.
        normals: ModelNet40 / ShapeNet part with normals (6 input channels).
        test_area: S3DIS fold: Area k is held out, the other five train.
        test_areas: the areas held out by name instead (the manifest's ``area``:
            ``Area_5``, or for ``contextnet3d prepare scenes`` a scene's folder);
            every other area of the manifest trains. None: ``Area_{test_area}``.
        classes: the class names of the prepared blocks' labels (label k is
            ``classes[k]``; label 255, a point without one, is left out of the loss
            and the scores). None: S3DIS's 13.
        channels: S3DIS input channels: ``xyz``, ``xyzrgb``, ``pointnet9``.
        blocks: S3DIS training blocks: ``grid`` (the prepared shards) or ``random``
            (fresh random blocks from the collected rooms every epoch).
        random_coverage: random blocks per room per epoch = ceil(coverage x points
            / num_points).
        rooms: the collected rooms random blocks are drawn from
            (``contextnet3d prepare s3dis RAW DATA/rooms --collect``), relative to
            the data folder unless absolute; validation scores the data folder's grid.
        val_split: ShapeNet part split scored during training (``val`` or ``test``).
        train_split: ShapeNet part split trained on (``train`` or ``trainval``).
        workers: DataLoader worker processes (0 loads in the main process).
    """

    num_points: int = 1024
    normals: bool = False
    test_area: int = 6
    test_areas: list[str] | None = None
    classes: list[str] | None = None
    channels: str = "pointnet9"
    blocks: str = "grid"
    random_coverage: float = 1.0
    rooms: str = "rooms"
    val_split: str = "test"
    train_split: str = "train"
    workers: int = 2

    def __post_init__(self) -> None:
        n = self.num_points
        if n < 2 or n & (n - 1):
            raise ConfigError(f"data.num_points must be a power of two >= 2 (a balanced k-d tree), got {n}")
        if not 1 <= self.test_area <= 6:
            raise ConfigError(f"data.test_area must be 1..6 (S3DIS has six areas), got {self.test_area}")
        if self.test_areas is not None and (not self.test_areas or len(set(self.test_areas)) != len(self.test_areas)):
            raise ConfigError(f"data.test_areas must name one or more different areas, got {list(self.test_areas)}")
        if self.classes is not None:
            names = list(self.classes)
            if not 1 <= len(names) <= 255 or len(set(names)) != len(names):
                raise ConfigError(f"data.classes must be 1-255 different names (label 255 is 'no label'), got {names}")
        _choice("data.channels", self.channels, tuple(S3DIS_CHANNELS))
        _choice("data.blocks", self.blocks, ("grid", "random"))
        _choice("data.val_split", self.val_split, ("val", "test"))
        _choice("data.train_split", self.train_split, ("train", "trainval"))
        _positive("data.random_coverage", self.random_coverage)
        _positive("data.workers", self.workers, zero=True)


@dataclass
class ModelConfig:
    """The network: a ``build_model`` name and its options.

    Attributes:
        name: any of ``contextnet3d.models.list_models()``.
        options: ``ContextNetConfig`` fields (``local_cues: false``, ``gate:
            identity``...) or PointNet constructor arguments, passed to ``build_model``.
    """

    name: str = "paper_cls"
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class OptimConfig:
    """Optimiser, schedules and batch, in PointNet's form: staircase decays counted
    in samples seen (step x global batch).

    Attributes:
        optimizer: ``adam``, ``adamw`` or ``sgd`` (momentum 0.9).
        lr: initial learning rate.
        weight_decay: L2 (``adam``/``sgd``) or decoupled (``adamw``) weight decay.
        batch_size: samples per step over all processes (the global batch).
        epochs: passes over the training set.
        lr_decay: learning rate factor every ``lr_decay_samples`` samples.
        lr_decay_samples: samples between learning-rate steps.
        lr_min: learning-rate floor.
        bn_momentum: initial BatchNorm momentum (PyTorch's: 1 - TensorFlow's decay).
        bn_momentum_decay: BatchNorm momentum factor every ``bn_decay_samples``.
        bn_decay_samples: samples between BatchNorm momentum steps.
        bn_momentum_min: BatchNorm momentum floor (PointNet: decay 0.99).
        grad_clip: gradient norm clipping (0 = off).
        label_smoothing: cross-entropy label smoothing.
        class_weights: ``none`` or ``inverse_sqrt_frequency`` (segmentation: class
            weights from the training labels, normalised to mean 1).
        schedule: ``step`` (PointNet's staircase above) or ``cosine``: a linear
            warm-up over ``warmup_steps``, then a half cosine from ``lr`` to
            ``lr_min`` over the run's steps (``run.max_steps``, else epochs x steps
            per epoch); it fits a fixed budget (the demo sets ``run.max_steps``).
        warmup_steps: steps of linear warm-up of the ``cosine`` schedule.
    """

    optimizer: str = "adam"
    lr: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 32
    epochs: int = 250
    lr_decay: float = 0.7
    lr_decay_samples: int = 200_000
    lr_min: float = 1e-5
    bn_momentum: float = 0.5
    bn_momentum_decay: float = 0.5
    bn_decay_samples: int = 200_000
    bn_momentum_min: float = 0.01
    grad_clip: float = 0.0
    label_smoothing: float = 0.0
    class_weights: str = "none"
    schedule: str = "step"
    warmup_steps: int = 0

    def __post_init__(self) -> None:
        _choice("optim.optimizer", self.optimizer, ("adam", "adamw", "sgd"))
        _choice("optim.schedule", self.schedule, ("step", "cosine"))
        _positive("optim.warmup_steps", self.warmup_steps, zero=True)
        _choice("optim.class_weights", self.class_weights, ("none", "inverse_sqrt_frequency"))
        for name in ("lr", "batch_size", "epochs", "lr_decay", "lr_decay_samples", "bn_decay_samples"):
            _positive(f"optim.{name}", getattr(self, name))
        for name in ("weight_decay", "lr_min", "grad_clip", "label_smoothing", "bn_momentum_min"):
            _positive(f"optim.{name}", getattr(self, name), zero=True)
        if not 0 < self.bn_momentum <= 1:
            raise ConfigError(f"optim.bn_momentum must be in (0, 1], got {self.bn_momentum}")


@dataclass
class AugmentConfig:
    """Training augmentation (evaluation has none).

    Attributes:
        rotate: axis of a uniform random rotation (``x``, ``y``, ``z``) or ``none``.
        scale_low, scale_high: random scale range (1, 1 = off).
        jitter_sigma, jitter_clip: Gaussian jitter of xyz (sigma 0 = off).
    """

    rotate: str = "none"
    scale_low: float = 1.0
    scale_high: float = 1.0
    jitter_sigma: float = 0.0
    jitter_clip: float = 0.05

    def __post_init__(self) -> None:
        _choice("augment.rotate", self.rotate, ("none", "x", "y", "z"))
        if not 0 < self.scale_low <= self.scale_high:
            raise ConfigError(
                f"augment.scale_low and scale_high need 0 < low <= high, got {self.scale_low}, {self.scale_high}"
            )
        _positive("augment.jitter_sigma", self.jitter_sigma, zero=True)
        _positive("augment.jitter_clip", self.jitter_clip)


@dataclass
class RunConfig:
    """How the run executes.

    Attributes:
        seed: seeds the model's initialisation, the data order, augmentation and
            dropout (a run is a pure function of config and seed).
        device: ``auto`` (CUDA when present), ``cpu``, ``cuda``, ``cuda:K``.
        precision: ``auto`` (bf16 on CUDA with bf16 support, fp16 on other CUDA,
            bf16 on CPUs with bfloat16 matrix units, else fp32), ``fp32``, ``bf16``,
            ``fp16`` (CUDA only).
        deterministic: deterministic kernels (``torch.use_deterministic_algorithms``).
        log_every: steps between progress/TensorBoard scalars.
        eval_every: epochs between validations (the last epoch is always validated).
        checkpoint_every: steps between mid-epoch checkpoints (0: at epoch ends only).
        max_steps: stop after this many steps (0: no limit; for budgets and tests).
        max_seconds: stop at the first step past this much training time (0: no limit).
    """

    seed: int = 0
    device: str = "auto"
    precision: str = "auto"
    deterministic: bool = False
    log_every: int = 20
    eval_every: int = 1
    checkpoint_every: int = 0
    max_steps: int = 0
    max_seconds: float = 0.0

    def __post_init__(self) -> None:
        _choice("run.precision", self.precision, ("auto", "fp32", "bf16", "fp16"))
        _positive("run.log_every", self.log_every)
        _positive("run.eval_every", self.eval_every)
        for name in ("checkpoint_every", "max_steps", "max_seconds", "seed"):
            _positive(f"run.{name}", getattr(self, name), zero=True)


@dataclass
class TrainConfig:
    """One training run.

    Attributes:
        task: ``cls`` (ModelNet40), ``partseg`` (ShapeNet part), ``semseg`` (S3DIS).
    """

    task: str = "cls"
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    run: RunConfig = field(default_factory=RunConfig)

    def __post_init__(self) -> None:
        _choice("task", self.task, TASKS)

    @property
    def dataset(self) -> str:
        return DATASET_OF_TASK[self.task]

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def shipped_configs() -> list[str]:
    """Names of the configs that come with the package."""
    return sorted(p.stem for p in CONFIGS.glob("*.yaml"))


def _source(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError(f"config file {path} not found")
        return path
    shipped = CONFIGS / f"{name_or_path}.yaml"
    if not shipped.is_file():
        raise ConfigError(
            f"{name_or_path!r} is neither a YAML file nor a shipped config; shipped: {shipped_configs()}"
        )
    return shipped


def load_config(name_or_path: str | Path, overrides: Sequence[str] = ()) -> TrainConfig:
    """A shipped config by name (``paper_cls``...) or a YAML file, with
    ``key=value`` overrides (``optim.lr=0.002``, ``model.options.local_cues=false``).

    Raises:
        ConfigError: unknown key, wrong type or invalid value, naming the key.
    """
    path = _source(name_or_path)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} is not key=value (e.g. optim.lr=0.002)")
    try:
        schema = OmegaConf.structured(TrainConfig)
        merged = OmegaConf.merge(schema, OmegaConf.load(path), OmegaConf.from_dotlist(list(overrides)))
        config = OmegaConf.to_object(merged)
    except OmegaConfBaseException as error:
        # OmegaConf's message names the key (full_key) and the expected type.
        raise ConfigError(f"{path}: {error}".replace("\n", "; ")) from None
    assert isinstance(config, TrainConfig)
    return config


def save_config(config: TrainConfig, path: Path) -> None:
    """The resolved config as YAML (loading it gives the same run)."""
    from contextnet3d.io import write_atomically

    text = OmegaConf.to_yaml(OmegaConf.structured(config))
    write_atomically(path, lambda p: p.write_text(text))


def config_from_dict(values: dict[str, Any]) -> TrainConfig:
    """A config from the dict stored in a checkpoint."""
    merged = OmegaConf.merge(OmegaConf.structured(TrainConfig), OmegaConf.create(values))
    config = OmegaConf.to_object(merged)
    assert isinstance(config, TrainConfig)
    return config
