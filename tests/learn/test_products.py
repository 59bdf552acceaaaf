"""The hidden layers' products by oneDNN: MKL's floats bit for bit, torch's gradients, and
taken where they apply."""

import pytest
import torch
from torch.profiler import ProfilerActivity, profile

from swarmcomm.learn.policy import HistoryNet
from swarmcomm.learn.products import (
    MIN_ROWS,
    ONEDNN,
    add_times_transposed_,
    linear,
    times,
    times_transposed,
    weight_gradient,
)
from swarmcomm.learn.tanh import linear_tanh, tanh

# (rows, contraction, columns) of the paper grid's hidden layers and their gradients: pair
# encoders of edge/2d (43 inputs) and link/2dsp (85), 128 -> 16, the heads of histories 2 and 8.
SHAPES = [(4000, 43, 128), (16001, 85, 128), (4000, 128, 16), (4001, 32, 64), (4000, 128, 64)]
SHAPES += [(4000, 16, 128), (80000, 64, 32), (300, 43, 128), (4000, 64, 2), (2000, 300, 64)]


@pytest.mark.parametrize(("rows", "inner", "columns"), SHAPES)
def test_products_are_mkls_bit_for_bit(rows, inner, columns):
    generator = torch.Generator().manual_seed(rows + inner + columns)
    x = torch.randn(rows, inner, generator=generator)
    weight = torch.randn(columns, inner, generator=generator) * 0.2
    bias = torch.randn(columns, generator=generator)
    out = torch.randn(rows, columns, generator=generator)
    assert torch.equal(times_transposed(x, weight), x.mm(weight.t()))
    assert torch.equal(times(x, weight.t().contiguous()), x.mm(weight.t().contiguous()))
    assert torch.equal(linear(x, weight, bias), torch.nn.functional.linear(x, weight, bias))
    assert torch.equal(
        add_times_transposed_(out.clone(), x, weight), out.clone().addmm_(x, weight.t())
    )
    assert torch.equal(weight_gradient(out, x), out.t().mm(x))


@pytest.mark.parametrize(("rows", "inner", "columns"), [(4000, 43, 128), (4000, 128, 16)])
def test_a_layer_by_onednn_has_torchs_outputs_and_gradients_bit_for_bit(rows, inner, columns):
    """`linear_tanh` (its products by oneDNN, its own backward) against autograd through
    ``tanh(F.linear(...))``, for inputs that need a gradient and inputs that do not."""
    generator = torch.Generator().manual_seed(7)
    x = torch.randn(rows, inner, generator=generator).requires_grad_()
    weight = (torch.randn(columns, inner, generator=generator) * 0.2).requires_grad_()
    bias = (torch.randn(columns, generator=generator) * 0.2).requires_grad_()
    cotangent = torch.randn(rows, columns, generator=generator)
    for inputs in (x, x.detach()):
        wanted = (inputs, weight, bias) if inputs.requires_grad else (weight, bias)
        results = []
        for layer in (linear_tanh, lambda *a: tanh(torch.nn.functional.linear(*a))):
            y = layer(inputs, weight, bias)
            results.append((y.detach(), *torch.autograd.grad(y, wanted, cotangent)))
        for ours, torchs in zip(*results, strict=True):
            assert torch.equal(ours, torchs)


@pytest.mark.skipif(not ONEDNN, reason="this torch has no oneDNN")
def test_a_value_fit_steps_hidden_products_go_to_onednn_and_small_ones_stay():
    net = HistoryNet(history=2, pair_dim=43, out_dim=1)
    pairs = torch.randn(500, 8, 43)  # a minibatch of whole trajectories, 4000 samples
    with profile(activities=[ProfilerActivity.CPU]) as big:
        net.forward_trajectories(pairs).square().mean().backward()
    with profile(activities=[ProfilerActivity.CPU]) as small:
        net(torch.randn(MIN_ROWS // 4, 2, 43)).sum().backward()
    counts = {event.key: event.count for event in big.key_averages()}
    assert counts.get("mkldnn::_linear_pointwise", 0) >= 4  # three layers forward, one backward
    assert "mkldnn::_linear_pointwise" not in {event.key for event in small.key_averages()}
