"""The training loop, readable top to bottom: set-up, then epochs of steps, a
validation pass per epoch, checkpoints, logs.

Run folder::

    RUN/config.yaml           the resolved config (loading it repeats the run)
    RUN/metrics.jsonl         one line per epoch
    RUN/tensorboard/          TensorBoard events
    RUN/checkpoints/last.pt   the latest position (epoch ends, every run.checkpoint_every steps)
    RUN/checkpoints/best.pt   the best validation score so far
    RUN/results.json          the final validation summary

Reproducibility: the model is initialised from ``run.seed``; the data order, the
augmentation and the dropout masks follow from (seed, epoch, position), and a
checkpoint restores every generator, so ``--resume`` after a kill continues with the
same batches and, with deterministic kernels, reaches the same weights as a run that
was never stopped.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn.modules.batchnorm import _BatchNorm
from torch.nn.parallel import DistributedDataParallel

from contextnet3d.io import write_atomically
from contextnet3d.progress import progress_bar
from contextnet3d.layers.global_batch_norm import use_global_batch_norm
from contextnet3d.train.checkpoints import load_checkpoint, restore_rng_states, rng_states, save_checkpoint
from contextnet3d.train.config import TrainConfig, save_config
from contextnet3d.train.data import EpochShardSampler, TransformedDataset, make_loader
from contextnet3d.train.distributed import World, all_reduce_sum, barrier, init_world, shutdown
from contextnet3d.train.evaluation import score, to_device
from contextnet3d.train.precision import autocast, resolve_device, resolve_precision
from contextnet3d.train.tasks import Task, make_task


class TrainingDiverged(RuntimeError):
    """The loss became NaN or infinite; the last good checkpoint is kept."""


class RunFolderError(ValueError):
    """A run folder that does not fit the request (exists without --resume, or has
    nothing to resume)."""


def learning_rate_factor(step: int, config: TrainConfig, total_steps: int = 0) -> float:
    """The learning rate's factor at ``step``. ``optim.schedule=step``: PointNet's
    staircase decay, counted in samples: lr x decay^floor(samples / decay_samples),
    floored at lr_min. ``cosine``: linear warm-up to 1 over ``warmup_steps``, then
    lr_min/lr + (1 - lr_min/lr) x (1 + cos(pi x progress)) / 2, progress going from
    0 after the warm-up to 1 at ``total_steps`` (and staying there).

    Args:
        step: optimiser steps taken.
        config: the run's config.
        total_steps: the run's length in steps (``cosine`` only).
    """
    o = config.optim
    floor = o.lr_min / o.lr
    if o.schedule == "cosine":
        if step < o.warmup_steps:
            return (step + 1) / o.warmup_steps
        span = max(1, total_steps - o.warmup_steps)
        progress = min(1.0, (step - o.warmup_steps) / span)
        return floor + (1.0 - floor) * 0.5 * (1.0 + math.cos(math.pi * progress))
    samples = step * o.batch_size
    return max(o.lr_min / o.lr, o.lr_decay ** (samples // o.lr_decay_samples))


def batchnorm_momentum(step: int, config: TrainConfig) -> float:
    """PointNet's BatchNorm decay schedule as PyTorch momentum (1 - decay)."""
    o = config.optim
    samples = step * o.batch_size
    return max(o.bn_momentum_min, o.bn_momentum * o.bn_momentum_decay ** (samples // o.bn_decay_samples))


def _optimizer(model: nn.Module, config: TrainConfig) -> torch.optim.Optimizer:
    o = config.optim
    params = model.parameters()
    if o.optimizer == "adam":
        return torch.optim.Adam(params, lr=o.lr, weight_decay=o.weight_decay)
    if o.optimizer == "adamw":
        return torch.optim.AdamW(params, lr=o.lr, weight_decay=o.weight_decay)
    return torch.optim.SGD(params, lr=o.lr, momentum=0.9, weight_decay=o.weight_decay)


@dataclass
class Position:
    """Where the run is: ``step`` optimiser steps in all, ``epoch`` the epoch under
    way (0-based), ``step_in_epoch`` its steps already done."""

    epoch: int = 0
    step: int = 0
    step_in_epoch: int = 0
    best: float = -math.inf
    train_seconds: float = 0.0
    loss_sum: float = 0.0
    loss_count: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)


class Trainer:
    """One training run of ``config`` on the prepared data in ``data_dir``,
    writing to ``run_dir``.

    Args:
        config: the resolved config.
        data_dir: the prepared dataset folder (its kind follows from the task).
        run_dir: the run folder (created; must be new unless ``resume``).
        resume: continue from ``run_dir/checkpoints/last.pt``.
        progress: tqdm bars (on rank 0 only).
        report: called on rank 0 with one line per epoch (loss, main metric, time),
            e.g. ``print``: what a log without progress bars shows.
    """

    def __init__(
        self, config: TrainConfig, data_dir: str | Path, run_dir: str | Path, *,
        resume: bool = False, progress: bool = True, report: Callable[[str], None] | None = None,
    ) -> None:  # fmt: skip
        self.config, self.data_dir, self.run_dir = config, Path(data_dir), Path(run_dir)
        self.resume, self.progress, self.report = resume, progress, report
        r = config.run
        self.device = resolve_device(r.device)
        self.world = init_world(self.device)
        if self.device.type == "cuda" and self.world.distributed:
            self.device = torch.device(f"cuda:{self.world.local_rank}")
            torch.cuda.set_device(self.device)
        self.precision = resolve_precision(r.precision, self.device)
        if config.optim.batch_size % self.world.size:
            raise ValueError(
                f"optim.batch_size={config.optim.batch_size} (the global batch) must divide by the "
                f"{self.world.size} processes"
            )
        self.local_batch = config.optim.batch_size // self.world.size
        if r.deterministic:
            torch.use_deterministic_algorithms(True)
            torch.backends.cudnn.benchmark = False

        self.task: Task = make_task(config, self.data_dir)
        train_base = self.task.dataset("train")
        self.val_base = self.task.dataset("val")
        self.train_data = TransformedDataset(train_base, self.task.transform("train"), r.seed)
        if len(self.train_data) < config.optim.batch_size:
            raise ValueError(
                f"{self.data_dir}: {len(self.train_data)} training samples, fewer than one batch "
                f"(optim.batch_size={config.optim.batch_size}); lower the batch size or add data"
            )
        self.sampler = self._train_sampler(train_base)

        torch.manual_seed(r.seed)  # the same initial weights in every process
        model = self.task.build_model().to(self.device)
        if self.world.distributed:
            # The statistics of the global batch, as one process would see them
            # (nn.SyncBatchNorm refuses CPU tensors; ours works with gloo too).
            model = use_global_batch_norm(model)
        self.model = model
        self.norms = [m for m in model.modules() if isinstance(m, _BatchNorm)]
        self.net: nn.Module = (
            DistributedDataParallel(model, device_ids=[self.device.index] if self.device.type == "cuda" else None)
            if self.world.distributed
            else model
        )
        self.optimizer = _optimizer(model, config)
        # The run's length, for schedules that span it (cosine).
        steps_per_epoch = len(self.train_data) // self.world.size // self.local_batch
        self.total_steps = r.max_steps or config.optim.epochs * steps_per_epoch
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(
            self.optimizer, lambda step: learning_rate_factor(step, config, self.total_steps)
        )
        self.scaler = torch.amp.GradScaler(self.device.type, enabled=self.precision == "fp16")
        self.loss_weight = self._loss_weight(train_base)
        # Dropout differs per process, as it would across the samples of one batch.
        torch.manual_seed(r.seed * 1_000_003 + 1 + self.world.rank)
        self.position = Position()
        self._prepare_run_dir()

    # -- set-up -------------------------------------------------------------
    def _train_sampler(self, base: Any) -> Any:
        from contextnet3d.s3dis.dataset import RoomWindowSampler, S3DISRandomBlocks

        if isinstance(base, S3DISRandomBlocks):
            return RoomWindowSampler(
                base, seed=self.config.run.seed, num_replicas=self.world.size, rank=self.world.rank
            )
        return EpochShardSampler(
            len(self.train_data), seed=self.config.run.seed, num_replicas=self.world.size, rank=self.world.rank
        )

    def _loss_weight(self, base: Any) -> torch.Tensor | None:
        if self.config.optim.class_weights == "none":
            return None
        from contextnet3d.s3dis.dataset import class_weights

        if not hasattr(base, "label_counts"):
            raise ValueError(
                f"optim.class_weights={self.config.optim.class_weights} needs per-point label counts, "
                f"which the {self.config.task} dataset does not give; use optim.class_weights=none"
            )
        return class_weights(base.label_counts()).to(self.device)

    @property
    def checkpoint_dir(self) -> Path:
        return self.run_dir / "checkpoints"

    def _prepare_run_dir(self) -> None:
        last = self.checkpoint_dir / "last.pt"
        if self.resume:
            if not last.is_file():
                raise RunFolderError(f"{self.run_dir}: nothing to resume (no checkpoints/last.pt); drop --resume")
            self._load(last)
        elif self.run_dir.exists() and any(self.run_dir.iterdir()):
            raise RunFolderError(
                f"{self.run_dir} already holds a run; pass --resume to continue it or choose a new folder"
            )
        if self.world.is_main:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            save_config(self.config, self.run_dir / "config.yaml")
        barrier(self.world)

    # -- checkpoints --------------------------------------------------------
    def _state(self) -> dict[str, Any]:
        p = self.position
        return {
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict(),
            "scaler": self.scaler.state_dict(),
            "rng": rng_states(),
            "epoch": p.epoch,
            "step": p.step,
            "step_in_epoch": p.step_in_epoch,
            "best": p.best,
            "train_seconds": p.train_seconds,
            "loss_sum": p.loss_sum,
            "loss_count": p.loss_count,
            "history": p.history,
            "config": self.config.to_dict(),
            "model_record": self.task.model_record(),
            "main_metric": self.task.main_metric,
            "world_size": self.world.size,
        }

    def _save(self, best: bool = False) -> None:
        if not self.world.is_main:
            return
        state = self._state()
        save_checkpoint(self.checkpoint_dir / "last.pt", state)
        if best:
            save_checkpoint(self.checkpoint_dir / "best.pt", state)

    def _load(self, path: Path) -> None:
        state = load_checkpoint(path, map_location=self.device)
        if state["config"] != self.config.to_dict():
            raise RunFolderError(
                f"{path} was written with another config; resume with the run's own "
                f"{self.run_dir / 'config.yaml'} (the same --set values) or start a new run folder"
            )
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        self.scaler.load_state_dict(state["scaler"])
        # RNG states are per process; a resumed run with another world size has
        # the same weights and data order but other dropout masks.
        if state["world_size"] == self.world.size and self.world.is_main:
            restore_rng_states(state["rng"])
        self.position = Position(
            epoch=state["epoch"], step=state["step"], step_in_epoch=state["step_in_epoch"],
            best=state["best"], train_seconds=state["train_seconds"], loss_sum=state["loss_sum"],
            loss_count=state["loss_count"], history=state["history"],
        )  # fmt: skip

    # -- the loop -----------------------------------------------------------
    def train_step(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """One optimiser step on a batch already on the device; returns the loss
        (not synchronised: reading it is left to the caller)."""
        momentum = batchnorm_momentum(self.position.step, self.config)
        for norm in self.norms:
            norm.momentum = momentum
        with autocast(self.precision, self.device):
            logits = self.task.forward(self.net, batch)
        loss = self.task.loss(logits, batch, self.loss_weight)
        self.optimizer.zero_grad(set_to_none=True)
        self.scaler.scale(loss).backward()
        if self.config.optim.grad_clip > 0:
            self.scaler.unscale_(self.optimizer)
            nn.utils.clip_grad_norm_(self.model.parameters(), self.config.optim.grad_clip)
        self.scaler.step(self.optimizer)
        self.scaler.update()
        self.scheduler.step()
        return loss.detach()

    def _check_finite(self, losses: list[torch.Tensor], first_step: int) -> np.ndarray:
        values = torch.stack(losses).float().cpu().numpy() if losses else np.zeros(0)
        bad = np.flatnonzero(~np.isfinite(values))
        if len(bad):
            last = self.checkpoint_dir / "last.pt"
            kept = f"the last good checkpoint is {last}" if last.is_file() else "no checkpoint was written yet"
            raise TrainingDiverged(
                f"the loss is {values[bad[0]]} at step {first_step + int(bad[0]) + 1} "
                f"(epoch {self.position.epoch + 1}); {kept}. Lower optim.lr, set optim.grad_clip, "
                "or use run.precision=fp32"
            )
        return values

    def _validate(self) -> dict[str, Any]:
        c = self.config
        summary, _ = score(
            self.task, self.model, self.val_base, device=self.device, precision=self.precision,
            batch_size=self.local_batch, workers=c.data.workers, seed=c.run.seed, world=self.world,
            progress=self.progress,
        )  # fmt: skip
        return summary

    def _out_of_budget(self, started: float) -> bool:
        r = self.config.run
        p = self.position
        if r.max_steps and p.step >= r.max_steps:
            return True
        return bool(r.max_seconds) and p.train_seconds + (time.perf_counter() - started) >= r.max_seconds

    def fit(self) -> dict[str, Any]:
        """Trains to the end (or the budget) and returns the final validation summary."""
        from torch.utils.tensorboard import SummaryWriter

        c, p, world = self.config, self.position, self.world
        writer = SummaryWriter(self.run_dir / "tensorboard", purge_step=p.step or None) if world.is_main else None
        if world.is_main:
            self._rewrite_metrics_log()
        summary: dict[str, Any] | None = None
        stopped = False
        try:
            while p.epoch < c.optim.epochs and not stopped:
                epoch_started = time.perf_counter()
                self.train_data.set_epoch(p.epoch)
                self.sampler.set_epoch(p.epoch, p.step_in_epoch * self.local_batch)
                loader = make_loader(
                    self.train_data, self.sampler, batch_size=self.local_batch, workers=c.data.workers,
                    drop_last=True, pin_memory=self.device.type == "cuda",
                )  # fmt: skip
                losses: list[torch.Tensor] = []
                pending_from = p.step
                self.net.train()
                # No summary line off a terminal: fit() logs its own line per epoch.
                bar = progress_bar(
                    loader, desc=f"epoch {p.epoch + 1}/{c.optim.epochs}", unit="step",
                    enabled=self.progress and world.is_main, summary=False, leave=False,
                    initial=p.step_in_epoch, total=p.step_in_epoch + len(loader),
                )  # fmt: skip
                started = time.perf_counter()
                for batch in bar:
                    losses.append(self.train_step(to_device(batch, self.device)))
                    p.step += 1
                    p.step_in_epoch += 1
                    due_log = p.step % c.run.log_every == 0
                    due_checkpoint = c.run.checkpoint_every and p.step % c.run.checkpoint_every == 0
                    out = self._out_of_budget(started)
                    if due_log or due_checkpoint or out:
                        # A sync point: the losses since the last check are read at once.
                        values = self._check_finite(losses, pending_from)
                        p.loss_sum, p.loss_count = p.loss_sum + float(values.sum()), p.loss_count + len(values)
                        losses, pending_from = [], p.step
                        if writer is not None:
                            writer.add_scalar("train/loss", float(values[-1]), p.step)
                            writer.add_scalar("train/lr", self.scheduler.get_last_lr()[0], p.step)
                        bar.set_postfix(loss=f"{values.mean():.4f}")
                    if due_checkpoint and not out:
                        p.train_seconds += time.perf_counter() - started
                        started = time.perf_counter()
                        self._save()
                    if out:
                        stopped = True
                        break
                values = self._check_finite(losses, pending_from)
                p.loss_sum, p.loss_count = p.loss_sum + float(values.sum()), p.loss_count + len(values)
                p.train_seconds += time.perf_counter() - started
                totals = all_reduce_sum(torch.tensor([p.loss_sum, p.loss_count], dtype=torch.float64), world)
                last_epoch = p.epoch + 1 == c.optim.epochs or stopped
                record: dict[str, Any] = {
                    "epoch": p.epoch + 1,
                    "step": p.step,
                    "train_loss": float(totals[0]) / max(float(totals[1]), 1.0),
                    "lr": self.scheduler.get_last_lr()[0],
                }
                if last_epoch or (p.epoch + 1) % c.run.eval_every == 0:
                    summary = self._validate()
                    record["val"] = summary
                record["seconds"] = time.perf_counter() - epoch_started
                if not stopped:  # a budget stop leaves the epoch part-done
                    p.epoch, p.step_in_epoch = p.epoch + 1, 0
                p.loss_sum, p.loss_count = 0.0, 0
                score_now = record.get("val", {}).get(self.task.main_metric)
                improved = score_now is not None and score_now > p.best
                if improved:
                    p.best = score_now
                p.history.append(record)
                self._save(best=improved)
                if world.is_main:
                    self._log_epoch(record, writer)
                    if self.report is not None:
                        self.report(self._epoch_line(record))
            if summary is None:
                summary = self._validate()
            if world.is_main:
                results = {"main_metric": self.task.main_metric, "best": p.best, "step": p.step,
                           "epochs": p.epoch, "train_seconds": p.train_seconds, "val": summary}  # fmt: skip
                write_atomically(self.run_dir / "results.json", lambda f: f.write_text(json.dumps(results, indent=2)))
            return summary
        finally:
            if writer is not None:
                writer.close()
            shutdown(world)

    # -- logs ---------------------------------------------------------------
    def _rewrite_metrics_log(self) -> None:
        """metrics.jsonl holds exactly the epochs of the checkpoint resumed from
        (a killed run may have logged an epoch whose checkpoint never landed)."""
        lines = "".join(json.dumps(r) + "\n" for r in self.position.history)
        write_atomically(self.run_dir / "metrics.jsonl", lambda f: f.write_text(lines))

    def _epoch_line(self, record: dict[str, Any]) -> str:
        line = f"epoch {record['epoch']}/{self.config.optim.epochs} step {record['step']}: loss {record['train_loss']:.4f}"
        score_now = record.get("val", {}).get(self.task.main_metric)
        if score_now is not None:
            line += f", {self.task.main_metric} {score_now:.4f}"
        return line + f" ({record['seconds']:.1f} s)"

    def _log_epoch(self, record: dict[str, Any], writer: Any) -> None:
        with (self.run_dir / "metrics.jsonl").open("a") as f:
            f.write(json.dumps(record) + "\n")
        if writer is not None and "val" in record:
            for key, value in record["val"].items():
                if isinstance(value, float):
                    writer.add_scalar(f"val/{key}", value, record["step"])
            writer.add_scalar("train/epoch_loss", record["train_loss"], record["step"])
