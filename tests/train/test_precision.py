"""Choosing the precision: auto takes bf16 only where it pays (CUDA, or CPUs with AMX),
fp16 needs CUDA, and a bf16 run on a CPU trains."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from contextnet3d.train import Trainer, load_config
from contextnet3d.train import precision as precision_module
from contextnet3d.train.precision import resolve_precision


def test_auto_on_a_cpu_without_amx_is_fp32(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(precision_module, "cpu_flags", lambda: {"avx512f", "avx512_bf16"})
    assert resolve_precision("auto", torch.device("cpu")) == "fp32"


def test_auto_on_a_cpu_with_amx_is_bf16(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(precision_module, "cpu_flags", lambda: {"avx512f", "amx_bf16", "amx_tile"})
    assert resolve_precision("auto", torch.device("cpu")) == "bf16"


def test_fp16_needs_cuda() -> None:
    with pytest.raises(ValueError, match="CUDA"):
        resolve_precision("fp16", torch.device("cpu"))


def test_an_explicit_choice_is_kept() -> None:
    assert resolve_precision("bf16", torch.device("cpu")) == "bf16"
    assert resolve_precision("fp32", torch.device("cpu")) == "fp32"


def test_a_bf16_run_on_a_cpu_trains(synthetic_s3dis: Path, tmp_path: Path) -> None:
    config = load_config("tiny_semseg", ["data.test_area=2", "data.num_points=256", "optim.batch_size=4",
                                         "data.workers=0", "run.max_steps=2", "run.precision=bf16"])  # fmt: skip
    trainer = Trainer(config, synthetic_s3dis, tmp_path / "run", progress=False)
    assert trainer.precision == "bf16"
    summary = trainer.fit()
    assert summary["miou"] is not None
    assert all(p.dtype == torch.float32 for p in trainer.model.parameters())  # autocast, not a cast
