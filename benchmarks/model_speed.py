"""Speed, size and FLOPs of every model preset against the straightforward baseline.

    python benchmarks/model_speed.py                # all presets, CPU, 2 threads
    python benchmarks/model_speed.py --presets paper_cls --reps 5

For each 3DContextNet preset: parameters, MB (float32), forward FLOPs (matmul/conv, by
torch.utils.flop_counter), forward (eval, inference mode) and forward+backward (train)
time in float32 and bf16 autocast, for the fast model and for the straightforward
version of the same function (benchmarks/model_baseline.py: Conv1d, torch.cat at every
dense and per-level join) measured in the same run, interleaved, best of --reps.
Ratios are baseline float32 time / time. PointNet (no T-Nets) is listed beside.
The machine is printed first; results also go to benchmarks/results/model_speed.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model_baseline import StraightContextNet  # noqa: E402

from contextnet3d.models import ContextNet3D, build_model  # noqa: E402

# (batch, points): the paper's classification setting is 8 x 1024; segmentation uses
# ShapeNet's 2048 and S3DIS's 4096-point blocks (smaller batches keep the run short).
SETTINGS = {
    "cls": (8, 1024),
    "partseg": (4, 2048),
    "semseg": (2, 4096),
}
CLASSES = {"cls": 40, "partseg": 50, "semseg": 13}
PAPER_TABLE = (
    "Paper, table 'model sizes and inference time' (classification, batch 8 x 1024, "
    "TensorFlow 1.1, GPU): PointNet 40 MB / 25.3 ms, PointNet++ SSG 8.7 MB / 82.4 ms, "
    "MSG 12 MB / 163.2 ms, MRG 24 MB / 87.0 ms, 3DContextNet 56.8 MB / 45.9 ms."
)


def machine() -> dict[str, object]:
    info: dict[str, object] = {"python": platform.python_version(), "torch": torch.__version__}
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("Model name", "CPU(s)", "Thread(s) per core"):
                info[key.strip()] = value.strip()
            if key.strip() == "Flags":
                flags = value.split()
                info["amx_bf16"] = "amx_bf16" in flags
                info["avx512_bf16"] = "avx512_bf16" in flags
    except (OSError, subprocess.CalledProcessError):
        info["lscpu"] = "unavailable"
    info["torch_threads"] = torch.get_num_threads()
    return info


def task_of(name: str) -> str:
    return "cls" if name.endswith("cls") else "partseg" if name.endswith("partseg") else "semseg"


def make_input(model: torch.nn.Module, task: str, batch: int, n: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    c = model.config.in_channels if isinstance(model, ContextNet3D) else model.in_channels  # type: ignore[union-attr]
    x = {"points": torch.randn(batch, n, c, generator=g)}
    if task == "partseg":
        x["category"] = torch.randint(0, 16, (batch,), generator=g)
    return x


def forward_fn(model: torch.nn.Module, x: dict, bf16: bool) -> Callable[[], None]:
    def run() -> None:
        model.eval()
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            model(**x)

    return run


def train_fn(model: torch.nn.Module, x: dict, bf16: bool) -> Callable[[], None]:
    def run() -> None:
        model.train()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out = model(**x)
        out.float().square().mean().backward()
        model.zero_grad(set_to_none=True)

    return run


def best_times(fns: dict[str, Callable[[], None]], reps: int) -> dict[str, float]:
    """Interleaved: every rep runs every function once, so load changes hit all alike."""
    for f in fns.values():
        f()  # warm-up (oneDNN primitive caches, allocator)
    best = {k: float("inf") for k in fns}
    for _ in range(reps):
        for k, f in fns.items():
            t0 = time.perf_counter()
            f()
            best[k] = min(best[k], time.perf_counter() - t0)
    return {k: v * 1e3 for k, v in best.items()}


def _inplace_addmm_flop(self_shape, a_shape, b_shape, *args, out_shape=None, **kwargs) -> int:  # type: ignore[no-untyped-def]
    """FlopCounterMode knows addmm but not the in-place addmm_ the fast path uses."""
    return 2 * a_shape[0] * a_shape[1] * b_shape[1]


def flops(model: torch.nn.Module, x: dict) -> int:
    """Matmul / conv FLOPs of one eval forward pass (2 per multiply-add)."""
    model.eval()
    mapping = {torch.ops.aten.addmm_: _inplace_addmm_flop}
    with torch.no_grad(), FlopCounterMode(display=False, custom_mapping=mapping) as counter:
        model(**x)
    return int(counter.get_total_flops())


def size(model: torch.nn.Module) -> tuple[int, float]:
    n = sum(p.numel() for p in model.parameters())
    return n, n * 4 / 1e6


def bench_preset(name: str, reps: int, batch: int | None, points: int | None) -> dict:
    task = task_of(name)
    b, n = SETTINGS[task]
    b, n = batch or b, points or n
    torch.manual_seed(0)
    model = build_model(name, num_classes=CLASSES[task])
    x = make_input(model, task, b, n)
    row: dict = {"preset": name, "batch": b, "points": n}
    row["params"], row["MB"] = size(model)
    row["GFLOP_fwd"] = flops(model, x) / 1e9
    fns: dict[str, Callable[[], None]] = {}
    if isinstance(model, ContextNet3D):
        base = StraightContextNet(model.config).load_from(model)
        model.eval()
        base.eval()
        with torch.no_grad():  # same function, or the comparison means nothing
            torch.testing.assert_close(model(**x), base(**x), rtol=1e-4, atol=1e-4)
        row["GFLOP_fwd_baseline"] = flops(base, x) / 1e9
        fns["base_fwd"] = forward_fn(base, x, False)
        fns["base_fwd_bf16"] = forward_fn(base, x, True)
        fns["base_train"] = train_fn(base, x, False)
    fns["fwd"] = forward_fn(model, x, False)
    fns["fwd_bf16"] = forward_fn(model, x, True)
    fns["train"] = train_fn(model, x, False)
    fns["train_bf16"] = train_fn(model, x, True)
    t = best_times(fns, reps)
    row.update({f"ms_{k}": v for k, v in t.items()})
    if "base_fwd" in t:
        row["x_fwd"] = t["base_fwd"] / t["fwd"]
        row["x_fwd_bf16"] = t["base_fwd"] / t["fwd_bf16"]
        row["x_train"] = t["base_train"] / t["train"]
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", nargs="*", default=None)
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batch", type=int, default=None)
    parser.add_argument("--points", type=int, default=None)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    presets = args.presets or [
        "paper_cls", "pointnet_cls", "kd_baseline_cls", "tiny_cls",
        "paper_partseg", "kd_baseline_partseg", "tiny_partseg",
        "paper_semseg", "pointnet_semseg", "kd_baseline_semseg", "tiny_semseg",
    ]
    info = machine()
    print("machine:", json.dumps(info))
    print(PAPER_TABLE)
    rows = []
    header = (
        "| preset | B x N | params | MB fp32 | GFLOP fwd (base) | fwd ms (base) | fwd bf16 ms (base) "
        "| fwd+bwd ms (base) | fwd+bwd bf16 ms | fwd x | fwd bf16 x | train x |"
    )
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for name in presets:
        r = bench_preset(name, args.reps, args.batch, args.points)
        rows.append(r)

        def cell(k: str, bk: str | None = None, fmt: str = "{:.1f}") -> str:
            s = fmt.format(r[k])
            if bk and bk in r:
                s += " (" + fmt.format(r[bk]) + ")"
            return s

        print(
            f"| {name} | {r['batch']} x {r['points']} | {r['params'] / 1e6:.2f} M | {r['MB']:.1f} "
            f"| {cell('GFLOP_fwd', 'GFLOP_fwd_baseline')} | {cell('ms_fwd', 'ms_base_fwd')} "
            f"| {cell('ms_fwd_bf16', 'ms_base_fwd_bf16')} | {cell('ms_train', 'ms_base_train')} "
            f"| {cell('ms_train_bf16')} | {r.get('x_fwd', float('nan')):.2f} "
            f"| {r.get('x_fwd_bf16', float('nan')):.2f} | {r.get('x_train', float('nan')):.2f} |",
            flush=True,
        )
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    (out / "model_speed.json").write_text(json.dumps({"machine": info, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
