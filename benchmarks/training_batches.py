"""What preparing a training batch costs against the training step it feeds.

For each task at the paper's sizes (ModelNet40 32 x 1024, ShapeNet part 32 x 2048,
S3DIS 24 x 4096), in one process: the time to make one batch in a loader worker
(read the samples, resample, augment as the task's config says, k-d order, collate)
against one optimiser step (forward, backward, Adam) of the paper's network on that
batch. Target: preparation <= 5 % of the step, so two loader workers hide it.

ModelNet40 and ShapeNet part samples come from in-memory clouds of the datasets'
sizes (10,000 and ~2,700 points); S3DIS samples are read from prepared shards of
synthetic rooms, as training reads them.

    python benchmarks/training_batches.py [--tasks cls,partseg,semseg] [--steps 1]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset, default_collate

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _timing import machine  # noqa: E402

from contextnet3d.s3dis import prepare  # noqa: E402
from contextnet3d.synthetic import write_s3dis_tree  # noqa: E402
from contextnet3d.train.config import load_config  # noqa: E402
from contextnet3d.train.data import TransformedDataset  # noqa: E402
from contextnet3d.train.tasks import make_task  # noqa: E402


class Clouds(Dataset):
    """In-memory samples shaped like a prepared dataset's items."""

    def __init__(self, count: int, points: int, parts: bool) -> None:
        rng = np.random.default_rng(0)
        self.items = []
        for i in range(count):
            xyz = rng.normal(size=(points, 3)).astype(np.float32)
            xyz /= np.linalg.norm(xyz, axis=1, keepdims=True)
            item = {"points": np.hstack([xyz, xyz]).astype(np.float32)}
            if parts:
                item.update(labels=rng.integers(0, 4, points), category=np.int64(0))
            else:
                item["label"] = np.int64(i % 40)
            self.items.append(item)

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict:
        return self.items[i]


def base_dataset(task_name: str, data_dir: Path):
    if task_name == "cls":
        return Clouds(64, 10_000, parts=False)
    if task_name == "partseg":
        return Clouds(64, 2_700, parts=True)
    return None


def measure(config_name: str, data_dir: Path, steps: int) -> tuple[float, float, int]:
    config = load_config(config_name)
    task = make_task(config, data_dir)
    base = base_dataset(config.task, data_dir) or task.dataset("train")
    data = TransformedDataset(base, task.transform("train"), seed=0)
    batch_size = config.optim.batch_size
    prep = []
    for k in range(3):
        start = time.perf_counter()
        batch = default_collate([data[(k * batch_size + i) % len(data)] for i in range(batch_size)])
        prep.append(time.perf_counter() - start)
    num_classes = 40 if config.task == "cls" else 50 if config.task == "partseg" else 13
    from contextnet3d.models import build_model

    extra = {"num_categories": 16} if config.task == "partseg" else {}
    model = build_model(config.model.name, num_classes=num_classes, in_channels=batch["points"].shape[-1] if config.task == "semseg" else 3, **extra)
    if config.task != "semseg":
        batch["points"] = batch["points"][..., :3]
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    step = []
    for _ in range(steps):
        start = time.perf_counter()
        logits = model(batch["points"], batch["category"]) if config.task == "partseg" else model(batch["points"])
        target = batch["label"] if config.task == "cls" else batch["labels"]
        loss = torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), target.reshape(-1))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        step.append(time.perf_counter() - start)
    return min(prep), min(step), batch_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", default="cls,partseg,semseg")
    parser.add_argument("--steps", type=int, default=1, help="timed steps per task (paper steps take seconds on a CPU)")
    args = parser.parse_args()
    print(machine())
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "blocks"
        if "semseg" in args.tasks:
            raw = write_s3dis_tree(Path(tmp) / "raw", areas=(1, 2), rooms_per_area=2, points_per_room=60_000)
            prepare(raw, data_dir, progress=False)
        for task in args.tasks.split(","):
            name = f"paper_{task}"
            prep, step, batch = measure(name, data_dir, args.steps)
            print(f"{name:14s} batch {batch:2d}: prepare {prep * 1e3:8.1f} ms, step {step * 1e3:9.1f} ms, "
                  f"prepare / step = {100 * prep / step:5.2f} %")


if __name__ == "__main__":
    main()
