"""The model benchmark on a CUDA device; exits 0 with a message when there is none.

    python benchmarks/gpu_model.py [--presets paper_cls ...] [--reps 20]

Same measurements as model_speed.py (fast model vs the straightforward baseline,
forward in eval / inference mode and forward+backward in train mode, float32 and bf16
autocast), timed with CUDA events after warm-up. The paper's 45.9 ms (classification,
8 x 1024, TensorFlow 1.1 on a 2017 GPU) is the reference printed beside.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model_baseline import StraightContextNet  # noqa: E402
from model_speed import CLASSES, PAPER_TABLE, SETTINGS, make_input, task_of  # noqa: E402

from contextnet3d.models import ContextNet3D, build_model  # noqa: E402


def cuda_ms(fn: Callable[[], None], reps: int) -> float:
    for _ in range(3):
        fn()
    torch.cuda.synchronize()
    times = []
    for _ in range(reps):
        start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        start.record()
        fn()
        end.record()
        torch.cuda.synchronize()
        times.append(start.elapsed_time(end))
    times.sort()
    return times[len(times) // 2]  # median: GPUs are quiet, medians are stable


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", nargs="*", default=["paper_cls", "pointnet_cls", "paper_partseg", "paper_semseg", "pointnet_semseg"])
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--batch", type=int, default=None)
    args = parser.parse_args()
    if not torch.cuda.is_available():
        print("gpu_model: no CUDA device; nothing measured (skipped)")
        return 0
    dev = torch.device("cuda")
    torch.backends.cuda.matmul.allow_tf32 = False  # float32 means float32 here
    torch.backends.cudnn.allow_tf32 = False
    print("device:", torch.cuda.get_device_name(dev), "torch", torch.__version__)
    print(PAPER_TABLE)
    rows = []
    for name in args.presets:
        task = task_of(name)
        b, n = SETTINGS[task]
        b = args.batch or (8 if task == "cls" else 16)
        torch.manual_seed(0)
        model = build_model(name, num_classes=CLASSES[task]).to(dev)
        x = {k: v.to(dev) for k, v in make_input(model, task, b, n).items()}
        models = {"fast": model}
        if isinstance(model, ContextNet3D):
            models["base"] = StraightContextNet(model.config).load_from(model).to(dev)
        row: dict = {"preset": name, "batch": b, "points": n}
        for label, m in models.items():
            for bf16 in (False, True):
                def fwd(m: torch.nn.Module = m, bf16: bool = bf16) -> None:
                    m.eval()
                    with torch.inference_mode(), torch.autocast("cuda", torch.bfloat16, enabled=bf16):
                        m(**x)

                def train(m: torch.nn.Module = m, bf16: bool = bf16) -> None:
                    m.train()
                    with torch.autocast("cuda", torch.bfloat16, enabled=bf16):
                        out = m(**x)
                    out.float().square().mean().backward()
                    m.zero_grad(set_to_none=True)

                tag = f"{label}_{'bf16' if bf16 else 'fp32'}"
                row[f"ms_fwd_{tag}"] = cuda_ms(fwd, args.reps)
                row[f"ms_train_{tag}"] = cuda_ms(train, args.reps)
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    (out / "gpu_model.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
