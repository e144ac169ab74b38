"""torchrun with two CPU processes (gloo): the ranks end with identical weights, and
their training steps are the steps of one process on the same global batch.

The comparison is of one step's update (final minus initial weights) with plain SGD.
The two runs sum the same gradients in another order, so they agree only to float32
rounding, and this network magnifies rounding fast: max-pooling and the gates pick
other elements once values move by an ulp. Measured: one process with 1 thread
against 2 threads differs by 2.7e-3 (relative) in its worst tensor after one step
and by 8e-2 after two; two processes against one differ by the same 2.7e-3 after
one step. BatchNorm's running statistics agree to 2e-6; with per-process
statistics (a plain BatchNorm under DDP) they would differ by the spread between
the two halves of the batch, orders of magnitude more."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from contextnet3d.train import Trainer, load_config

from .conftest import subprocess_env

# Dropout off: its masks are drawn per process, so they cannot match one process.
SETS = ["data.test_area=2", "data.num_points=256", "optim.batch_size=8", "data.workers=0",
        "optim.epochs=1", "run.max_steps=1", "model.options.dropout=0.0", "optim.optimizer=sgd",
        "optim.lr=0.1"]  # fmt: skip


@pytest.mark.slow
def test_two_processes_train_the_weights_of_one_with_the_same_global_batch(
    synthetic_s3dis: Path, tmp_path: Path
) -> None:
    worker = Path(__file__).with_name("distributed_worker.py")
    run = tmp_path / "ddp"
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
               str(worker), str(synthetic_s3dis), str(run), *SETS]  # fmt: skip
    done = subprocess.run(command, env=subprocess_env(), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-4000:]
    ranks = [torch.load(run / f"rank_{r}.pt", weights_only=True) for r in (0, 1)]
    for name, tensor in ranks[0].items():
        assert torch.equal(tensor, ranks[1][name]), f"ranks differ in {name}"

    single = Trainer(load_config("tiny_semseg", SETS), synthetic_s3dis, tmp_path / "one", progress=False)
    initial = {name: t.clone() for name, t in single.model.state_dict().items()}
    single.fit()
    for name, tensor in single.model.state_dict().items():
        if not tensor.is_floating_point():
            assert torch.equal(ranks[0][name], tensor), name
            continue
        one_process, two_processes = tensor - initial[name], ranks[0][name] - initial[name]
        error = (two_processes - one_process).norm() / one_process.norm().clamp_min(1e-12)
        limit = 1e-4 if "running_" in name else 1e-2
        assert error < limit, f"{name}: the two-process update differs by {float(error):.2e} (relative)"
