"""Whole-scene inference against the network's forward passes alone, in one process.

``predict_scene`` on a real S3DIS room (covering, features, k-d order per pass,
batched forward passes, softmax, averaging per point) is timed against a bare loop
of the same network over the very same batches of passes, built beforehand. Rounds
alternate, the best of each side is kept. Target: predict within 1.2x the forward
passes. Also prints points labelled per second.

    python benchmarks/predict_overhead.py [--model paper_semseg] [--num-point 4096]
        [--batch-size 8] [--rounds 1] [--threads 2] [--device cpu]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _timing import machine  # noqa: E402

from contextnet3d.inference import PredictOptions, Predictor, cover_scene, predict_scene  # noqa: E402
from contextnet3d.inference.features import network_input, pass_features  # noqa: E402
from contextnet3d.models import build_model  # noqa: E402
from contextnet3d.s3dis import CLASSES, load_room  # noqa: E402

ROOM = Path(__file__).resolve().parents[2] / "shared/data/s3dis/Stanford3dDataset_v1.2_Aligned_Version/Area_1/conferenceRoom_1"


def bare_batches(predictor: Predictor, room, options: PredictOptions) -> list[torch.Tensor]:
    """The network inputs predict_scene feeds, batch by batch (padded as it pads)."""
    cover = cover_scene(room.xy64, room.xy64.max(axis=0), options.cover(predictor.num_point))
    maxima = room.xyz.max(axis=0).astype(np.float64)
    origins = cover.origins[cover.pass_block]
    batches = []
    for start in range(0, cover.num_passes, options.batch_size):
        take = np.minimum(np.arange(start, start + options.batch_size), cover.num_passes - 1)
        features = pass_features(room.xyz, room.rgb, maxima, cover.pass_points[take], origins[take], block_size=1.0)
        batches.append(torch.from_numpy(network_input(features, predictor.channels)[0]))
    return batches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--room", type=Path, default=ROOM)
    parser.add_argument("--model", default="paper_semseg")
    parser.add_argument("--num-point", type=int, default=4096)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--stride", type=float, default=0.5)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    room = load_room(args.room)
    torch.manual_seed(0)
    model = build_model(args.model, num_classes=len(CLASSES), in_channels=9)
    predictor = Predictor.from_model(model, channels="pointnet9", num_point=args.num_point,
                                     class_names=list(CLASSES), device=args.device)  # fmt: skip
    options = PredictOptions(stride=args.stride, batch_size=args.batch_size, probabilities=False)
    batches = bare_batches(predictor, room, options)
    sync = torch.cuda.synchronize if predictor.device.type == "cuda" else (lambda: None)

    def bare() -> None:
        with torch.inference_mode():
            for x in batches:
                torch.softmax(predictor.model(x.to(predictor.device)), -1).cpu()
        sync()

    bare()  # warm-up (allocator, kernels)
    best_predict = best_bare = float("inf")
    for _ in range(args.rounds):
        start = time.perf_counter()
        prediction = predict_scene(predictor, room, options)
        sync()
        best_predict = min(best_predict, time.perf_counter() - start)
        start = time.perf_counter()
        bare()
        best_bare = min(best_bare, time.perf_counter() - start)
    print(machine())
    print(f"device {predictor.device}, torch threads {args.threads}")
    print(f"room {args.room.parent.name}/{args.room.name}: {len(room)} points, {prediction.num_blocks} blocks, "
          f"{prediction.num_passes} passes of {args.num_point} ({len(batches)} batches of {args.batch_size}), "
          f"model {args.model}")  # fmt: skip
    print(f"predict_scene {best_predict:.2f} s, forward passes alone {best_bare:.2f} s, "
          f"ratio {best_predict / best_bare:.3f} (target <= 1.2)")  # fmt: skip
    print(f"points labelled per second: {len(room) / best_predict:,.0f}")


if __name__ == "__main__":
    main()
