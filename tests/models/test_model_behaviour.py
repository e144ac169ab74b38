"""Eval determinism, learning, mixed precision and export."""

from __future__ import annotations

import importlib.util

import pytest
import torch
import torch.nn.functional as F

from contextnet3d.models import build_model

from .model_helpers import inputs, randomize_batch_norm


@pytest.mark.parametrize("name", ["tiny_cls", "tiny_partseg", "pointnet_semseg", "pointnet_partseg"])
def test_eval_mode_is_deterministic_and_train_mode_uses_dropout(name: str) -> None:
    torch.manual_seed(0)
    model = build_model(name, num_classes=5)
    x = inputs(model)
    model.eval()
    with torch.no_grad():
        assert torch.equal(model(**x), model(**x))
    model.train()
    torch.manual_seed(1)
    a = model(**x)
    torch.manual_seed(2)
    b = model(**x)
    assert not torch.equal(a, b)  # dropout 0.5 is active in training


def test_tiny_model_overfits_a_handful_of_clouds() -> None:
    torch.manual_seed(0)
    model = build_model("tiny_cls", num_classes=4, dropout=0.0)
    clouds = torch.randn(8, 64, 3)
    labels = torch.tensor([0, 1, 2, 3, 0, 1, 2, 3])
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    first = None
    for _ in range(80):
        loss = F.cross_entropy(model(clouds), labels)
        first = loss.item() if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert first is not None and first > 1.0
    assert loss.item() < 0.05
    model.eval()
    with torch.no_grad():
        assert torch.equal(model(clouds).argmax(1), labels)


def test_pointnet_part_segmentation_learns_parts_that_depend_on_the_category() -> None:
    # The same clouds carry different part labels in two categories: only a model
    # that reads the category can fit both.
    torch.manual_seed(0)
    model = build_model(
        "pointnet_partseg", num_classes=4, num_categories=2, dropout=0.0,
        point_widths=(32, 64, 64, 128, 256), seg_widths=(64, 64, 32),
    )  # fmt: skip
    clouds = torch.randn(3, 64, 3).repeat(2, 1, 1)
    category = torch.tensor([0, 0, 0, 1, 1, 1])
    labels = (clouds[..., 0] > 0).long() + 2 * category[:, None]
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    # Long enough for the BatchNorm running statistics, which eval uses, to settle.
    for _ in range(150):
        loss = F.cross_entropy(model(clouds, category).transpose(1, 2), labels)
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        accuracy = (model(clouds, category).argmax(-1) == labels).float().mean().item()
    assert accuracy > 0.95


def test_tiny_segmentation_overfits_point_labels() -> None:
    torch.manual_seed(0)
    model = build_model("tiny_semseg", num_classes=3, dropout=0.0)
    clouds = torch.randn(4, 64, 9)
    labels = (clouds[..., 0] > 0).long() + (clouds[..., 1] > 1).long()  # learnable rule
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    for _ in range(60):
        loss = F.cross_entropy(model(clouds).transpose(1, 2), labels)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.15


@pytest.mark.parametrize("name", ["tiny_cls", "tiny_semseg", "tiny_partseg", "paper_cls"])
def test_bf16_autocast_is_finite_and_close_to_fp32(name: str) -> None:
    torch.manual_seed(0)
    model = build_model(name, num_classes=5)
    randomize_batch_norm(model)
    x = inputs(model, batch=2)
    model.train()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = model(**x)
    out.float().square().mean().backward()
    assert torch.isfinite(out.float()).all()
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)
    model.eval()
    with torch.no_grad():
        ref = model(**x)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            low = model(**x).float()
    assert torch.isfinite(low).all()
    assert (low - ref).abs().max() <= 0.05 * ref.abs().max() + 1e-3


def test_attention_runs_in_float32_under_autocast() -> None:
    model = build_model("tiny_cls", num_classes=5).eval()
    seen: list[torch.dtype] = []
    orig = torch.softmax

    def spy(x: torch.Tensor, *a: object, **k: object) -> torch.Tensor:
        seen.append(x.dtype)
        return orig(x, *a, **k)  # type: ignore[arg-type]

    torch.softmax = spy  # type: ignore[assignment]
    try:
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
            model(**inputs(model))
    finally:
        torch.softmax = orig  # type: ignore[assignment]
    assert seen and all(d == torch.float32 for d in seen)


@pytest.mark.parametrize("name", ["tiny_cls", "tiny_partseg", "paper_semseg"])
def test_torch_export_at_fixed_n(name: str) -> None:
    torch.manual_seed(0)
    model = build_model(name, num_classes=5).eval()
    randomize_batch_norm(model)
    x = inputs(model, batch=2)
    args = tuple(x.values())
    exported = torch.export.export(model, args)
    with torch.no_grad():
        torch.testing.assert_close(exported.module()(*args), model(*args), rtol=1e-5, atol=1e-5)


@pytest.mark.skipif(
    importlib.util.find_spec("onnx") is None or importlib.util.find_spec("onnxscript") is None,
    reason="onnx / onnxscript not installed (torch.export is tested instead)",
)
def test_onnx_export(tmp_path: object) -> None:
    model = build_model("tiny_cls", num_classes=5).eval()
    x = inputs(model)["points"]
    torch.onnx.export(model, (x,), str(tmp_path) + "/tiny_cls.onnx")  # type: ignore[operator]
