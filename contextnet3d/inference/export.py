"""Deployable models: a checkpoint's network as ONNX or a ``torch.export`` program.

The exported graph is the network alone. Its input contract, which the
preprocessing must meet exactly as ``predict_scene`` does:

- ``points``: float32 (B, num_point, C), C = 3 (``xyz``: cx, cy, z), 6 (``xyzrgb``)
  or 9 (``pointnet9``: plus x, y, z divided by the scene's maxima), each pass in
  k-d order (``contextnet3d.kd_order`` on its first three channels); num_point is
  the checkpoint's (fixed in the graph), B is dynamic;
- output ``logits``: float32 (B, num_point, classes), in the same point order.

The k-d ordering, the block covering and the averaging of probabilities stay
outside the graph (they are data-dependent sorts a graph runtime does poorly).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

import torch

from contextnet3d.inference.predictor import Predictor
from contextnet3d.io import write_atomically

ExportFormat = Literal["onnx", "torch-export"]


def example_input(predictor: Predictor, batch: int = 2, seed: int = 0) -> torch.Tensor:
    """A random input of the network's shape in k-d order (for tracing and checks)."""
    import numpy as np

    from contextnet3d import kd_order
    from contextnet3d.train.config import S3DIS_CHANNELS

    rng = np.random.default_rng(seed)
    points = rng.random((batch, predictor.num_point, S3DIS_CHANNELS[predictor.channels]), dtype=np.float32)
    order = kd_order(np.ascontiguousarray(points[:, :, :3]))
    return torch.from_numpy(np.take_along_axis(points, order[:, :, None], axis=1))


def export_model(predictor: Predictor, out: str | os.PathLike[str], fmt: ExportFormat) -> dict[str, Any]:
    """Writes the network to ``out`` (atomically) and returns its input contract.

    Args:
        predictor: the network (on any device; exported from the CPU).
        out: the file to write (``.onnx`` or ``.pt2`` by convention).
        fmt: ``onnx`` (opset of torch's dynamo exporter; needs the ``onnx``
            extra) or ``torch-export`` (a ``torch.export`` program, loaded with
            ``torch.export.load``).
    """
    out = Path(out)
    model = predictor.model.to("cpu").eval()
    example = example_input(predictor)
    batch = torch.export.Dim("batch", min=1, max=4096)
    contract = {
        "input": "points",
        "shape": ["batch", predictor.num_point, int(example.shape[-1])],
        "channels": predictor.channels,
        "order": "k-d order of each pass (contextnet3d.kd_order on channels 0:3)",
        "output": "logits",
        "output_shape": ["batch", predictor.num_point, predictor.num_classes],
        "class_names": predictor.class_names,
        # How each block's points were cut and centred in training: a deployment
        # must build its passes in the same frame (None: the checkpoint predates it).
        "block_features": predictor.features,
        "block_size": predictor.block_size,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    with torch.inference_mode(False), torch.no_grad():
        if fmt == "onnx":
            program = torch.onnx.export(
                model, (example,), input_names=["points"], output_names=["logits"],
                dynamic_shapes={"points": {0: batch}}, dynamo=True, verbose=False,
            )  # fmt: skip
            assert program is not None
            write_atomically(out, lambda p: program.save(str(p)))
        elif fmt == "torch-export":
            exported = torch.export.export(model, (example,), dynamic_shapes={"points": {0: batch}})
            # torch.export.save wants its archive to end in .pt2, so the
            # temporary does too.
            temporary = out.with_name(f".{out.stem}.tmp-{os.getpid()}.pt2")
            try:
                torch.export.save(exported, str(temporary))
                os.replace(temporary, out)
            finally:
                temporary.unlink(missing_ok=True)
        else:
            raise ValueError(f"format must be onnx or torch-export, got {fmt!r}")
    predictor.model.to(predictor.device)
    return contract


def check_onnx(predictor: Predictor, path: str | os.PathLike[str], *, tolerance: float = 1e-4) -> float:
    """The largest difference between onnxruntime's logits and PyTorch's on a
    random input of three passes.

    Raises:
        ImportError: onnxruntime is not installed (the ``onnx`` extra).
        ValueError: the difference exceeds ``tolerance``.
    """
    import onnxruntime

    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    x = example_input(predictor, batch=3, seed=1)
    with torch.no_grad():
        expected = predictor.model.to("cpu")(x).numpy()
    predictor.model.to(predictor.device)
    got = session.run(["logits"], {"points": x.numpy()})[0]
    difference = float(abs(got - expected).max())
    if not difference <= tolerance:
        raise ValueError(f"{path}: onnxruntime's logits differ from PyTorch's by {difference:.3g} (> {tolerance})")
    return difference
