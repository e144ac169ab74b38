"""The trainer's time per step against a bare forward + backward + optimiser step of
the same model on the same batches, in one process.

The trainer's figure is its own training clock (``results.json``'s train_seconds:
the epoch loop with data loading in the main process, loss checks, logging,
progress and schedules, without set-up and validation); the bare loop runs the same
network, optimiser and batches, collated beforehand. Rounds alternate, the best of
each side is kept. Target: the trainer within 10 % of the bare step.

    python benchmarks/trainer_overhead.py [--config tiny_semseg] [--steps 30] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import torch
from torch.utils.data import default_collate

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _timing import machine  # noqa: E402

from contextnet3d.s3dis import prepare  # noqa: E402
from contextnet3d.synthetic import write_s3dis_tree  # noqa: E402
from contextnet3d.train import Trainer, load_config  # noqa: E402
from contextnet3d.train.evaluation import to_device  # noqa: E402


def trainer_step(config_name: str, sets: list[str], data: Path, run: Path) -> tuple[float, Trainer]:
    trainer = Trainer(load_config(config_name, sets), data, run, progress=False)
    trainer.fit()
    results = json.loads((run / "results.json").read_text())
    return results["train_seconds"] / results["step"], trainer


def bare_step(trainer: Trainer, steps: int) -> float:
    """The same network and batches, the loop reduced to the arithmetic."""
    config = trainer.config
    fresh = Trainer(config, trainer.data_dir, trainer.run_dir.with_name(trainer.run_dir.name + "_bare"), progress=False)
    model, task = fresh.model, fresh.task
    optimizer = torch.optim.Adam(model.parameters(), lr=config.optim.lr)
    fresh.train_data.set_epoch(0)
    order = list(fresh.sampler)
    b = fresh.local_batch
    per_epoch = len(order) // b
    batches = [to_device(default_collate([fresh.train_data[i] for i in order[(k % per_epoch) * b :][:b]]), fresh.device)
               for k in range(steps)]  # fmt: skip
    model.train()
    start = time.perf_counter()
    for batch in batches:
        loss = task.loss(task.forward(model, batch), batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    loss.item()
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="tiny_semseg")
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(machine())
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    with tempfile.TemporaryDirectory() as tmp:
        raw = write_s3dis_tree(Path(tmp) / "raw", areas=(1, 2), rooms_per_area=3, points_per_room=40_000)
        prepare(raw, Path(tmp) / "blocks", progress=False)
        sets = ["data.test_area=2", "data.workers=0", f"run.max_steps={args.steps}", "optim.epochs=1000",
                "run.eval_every=1000", *args.sets]
        looped, bare = [], []
        for k in range(args.rounds):
            seconds, trainer = trainer_step(args.config, sets, Path(tmp) / "blocks", Path(tmp) / f"run_{k}")
            looped.append(seconds)
            bare.append(bare_step(trainer, args.steps))
            print(f"round {k + 1}: trainer {looped[-1] * 1e3:.1f} ms/step, bare {bare[-1] * 1e3:.1f} ms/step")
        ratio = min(looped) / min(bare)
        c = trainer.config
        print(f"{args.config} ({c.model.name}, batch {c.optim.batch_size} x {c.data.num_points}): trainer "
              f"{min(looped) * 1e3:.1f} ms/step, bare {min(bare) * 1e3:.1f} ms/step, ratio {ratio:.3f}")


if __name__ == "__main__":
    main()
