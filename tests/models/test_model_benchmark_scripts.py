"""The benchmark scripts keep working (tiny sizes; no timing is asserted)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest
import torch

from .model_helpers import REPO


def test_model_speed_rows_have_every_figure() -> None:
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        spec = importlib.util.spec_from_file_location("model_speed", REPO / "benchmarks" / "model_speed.py")
        assert spec is not None and spec.loader is not None
        bench = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(bench)
        row = bench.bench_preset("tiny_cls", reps=1, batch=2, points=64)
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    for key in ["params", "MB", "GFLOP_fwd", "GFLOP_fwd_baseline", "ms_fwd", "ms_fwd_bf16",
                "ms_train", "ms_train_bf16", "ms_base_fwd", "x_fwd", "x_train"]:
        assert key in row
    # The fast path does fewer FLOPs than the concatenating baseline, never more.
    assert 0 < row["GFLOP_fwd"] < row["GFLOP_fwd_baseline"]


def test_gpu_script_skips_cleanly_without_cuda() -> None:
    if torch.cuda.is_available():
        pytest.skip("CUDA is present: this checks the skip without it")
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "gpu_model.py")],
        capture_output=True, text=True, cwd=REPO, timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "skipped" in out.stdout
