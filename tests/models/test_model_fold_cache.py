"""The BatchNorm-folded weights kept between inference calls: reused while nothing
changed, recomputed after every kind of change, never used where gradients are on.
The reference for each output is the same model run with gradients on, which folds
afresh from the current parameters."""

from __future__ import annotations

import copy

import torch

from contextnet3d.layers import TreeLinear

from .model_helpers import eval_model, inputs, randomize_batch_norm


def fresh(model: torch.nn.Module, x: dict[str, torch.Tensor]) -> torch.Tensor:
    with torch.enable_grad():
        return model(**x).detach()


def cached(model: torch.nn.Module, x: dict[str, torch.Tensor]) -> torch.Tensor:
    with torch.no_grad():
        return model(**x)


def tiny(seed: int = 0) -> tuple[torch.nn.Module, dict[str, torch.Tensor]]:
    model = eval_model("tiny_semseg", seed=seed)
    return model, inputs(model)


def test_folded_weights_are_kept_between_calls_without_gradients() -> None:
    layer = TreeLinear([4, 3], 6).eval()
    randomize_batch_norm(layer)
    with torch.no_grad():
        first = layer.effective_weights()
        assert layer.effective_weights() is first
    with torch.enable_grad():
        assert layer.effective_weights() is not first  # recomputed for autograd


def test_kept_weights_give_the_same_output_as_folding_afresh() -> None:
    for name in ["tiny_cls", "tiny_partseg", "tiny_semseg", "pointnet_partseg"]:
        model = eval_model(name)
        x = inputs(model)
        cached(model, x)
        torch.testing.assert_close(cached(model, x), fresh(model, x), rtol=0, atol=0)


def test_in_place_changes_to_parameters_are_seen() -> None:
    model, x = tiny()
    before = cached(model, x)
    with torch.no_grad():
        for p in model.parameters():
            p.mul_(1.1)
    after = cached(model, x)
    assert not torch.allclose(after, before)
    torch.testing.assert_close(after, fresh(model, x), rtol=0, atol=0)


def test_load_state_dict_a_training_step_and_a_dtype_change_are_seen() -> None:
    model, x = tiny(0)
    other, _ = tiny(1)
    cached(model, x)
    model.load_state_dict(other.state_dict())
    torch.testing.assert_close(cached(model, x), fresh(other, x), rtol=0, atol=0)

    # A training step moves the weights and the BatchNorm statistics in place.
    model.train()
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    model(**x).square().mean().backward()
    opt.step()
    model.eval()
    torch.testing.assert_close(cached(model, x), fresh(model, x), rtol=0, atol=0)

    model.double()
    x64 = {k: v.double() if v.is_floating_point() else v for k, v in x.items()}
    out = cached(model, x64)
    assert out.dtype == torch.float64
    torch.testing.assert_close(out, fresh(model, x64), rtol=0, atol=0)


def test_gradients_in_eval_mode_are_those_of_the_parameters() -> None:
    model, x = tiny()
    twin = copy.deepcopy(model)
    cached(model, x)  # a kept fold must not stand in for the parameters
    for m in (model, twin):
        m(**x).square().mean().backward()
    for (name, p), q in zip(model.named_parameters(), twin.parameters()):
        assert p.grad is not None and q.grad is not None, name
        torch.testing.assert_close(p.grad, q.grad, rtol=0, atol=0)
    assert any(p.grad.abs().sum() > 0 for p in model.parameters() if p.grad is not None)


def test_inference_mode_works_and_is_reused_by_no_grad_calls() -> None:
    model, x = tiny()
    with torch.inference_mode():
        a = model(**x)
    torch.testing.assert_close(cached(model, x), a.clone(), rtol=0, atol=0)
