"""Peak resident memory of the data side of an S3DIS training epoch, against the size
of the prepared dataset it reads.

A prepared folder of synthetic rooms is copied shard by shard (the copies under other
room names, in all six areas) until it holds ``--gigabytes`` of shards; then one epoch
of ``S3DISBlocks`` over five areas is read through a DataLoader with two workers, as
training reads it (shuffled, transformed, collated). Reported: the peak RSS of the main
process and of the largest worker (``getrusage``), beside the dataset's size. Target: the
data side stays under 1 GB whatever the dataset's size.

    python benchmarks/s3dis_loader_memory.py [--gigabytes 2]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import polars as pl
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _timing import machine  # noqa: E402

from contextnet3d.s3dis import load_manifest, prepare  # noqa: E402
from contextnet3d.s3dis.dataset import S3DISBlocks, fold_areas  # noqa: E402
from contextnet3d.synthetic import write_s3dis_tree  # noqa: E402
from contextnet3d.train.data import EpochShardSampler, TransformedDataset, make_loader  # noqa: E402
from contextnet3d.transforms import evaluation_pipeline  # noqa: E402


def replicate(prepared: Path, out: Path, gigabytes: float) -> int:
    """Copies the shards of ``prepared`` into ``out`` until it holds ``gigabytes``."""
    manifest = load_manifest(prepared)
    shards = sorted(set(manifest["shard"].to_list()))
    frames, total, k = [], 0, 0
    while total < gigabytes * 2**30:
        for shard in shards:
            area = f"Area_{k % 6 + 1}"
            name = f"{area}/copy_{k}.blocks"
            (out / area).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(prepared / shard, out / name)
            total += (out / name).stat().st_size
            rows = manifest.filter(pl.col("shard") == shard)
            frames.append(rows.with_columns(pl.lit(area).alias("area"), pl.lit(f"copy_{k}").alias("room"),
                                            pl.lit(name).alias("shard")))  # fmt: skip
            k += 1
    pl.concat(frames).write_parquet(out / "manifest.parquet")
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gigabytes", type=float, default=2.0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(machine())
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        raw = write_s3dis_tree(root / "raw", areas=(1,), rooms_per_area=2, points_per_room=60_000)
        prepare(raw, root / "one", progress=False)
        size = replicate(root / "one", root / "many", args.gigabytes)
        base = S3DISBlocks(root / "many", fold_areas(6, "train"))
        data = TransformedDataset(base, evaluation_pipeline(4096), seed=0)
        sampler = EpochShardSampler(len(data), seed=0)
        loader = make_loader(data, sampler, batch_size=24, workers=args.workers, drop_last=True, pin_memory=False)
        start = time.perf_counter()
        batches = 0
        for batch in loader:
            batches += 1
            assert batch["points"].shape == (24, 4096, 9)
        seconds = time.perf_counter() - start
        main_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        worker_peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20
        print(f"torch {torch.__version__}; dataset {size / 2**30:.2f} GiB of shards, {len(base)} blocks read in "
              f"{batches} batches ({seconds:.1f} s, {args.workers} workers)")
        print(f"peak RSS: main process {main_peak:.2f} GiB, largest worker {worker_peak:.2f} GiB")


if __name__ == "__main__":
    main()
