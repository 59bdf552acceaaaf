"""The compiled tanh: torch's values to float rounding, torch's gradient, torch's edge cases."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from numba import njit

from swarmcomm.learn.accelerate.tanh import _tanh_kernel, linear_tanh, tanh, tanh_scalar


def _ulps_from_exact(values: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """|values - tanh(x)| in units of the float32 spacing at tanh(x) (computed in float64)."""
    exact = torch.tanh(x.double())
    spacing = torch.nextafter(exact.float().abs(), torch.tensor(2.0)) - exact.float().abs()
    return (values.double() - exact).abs() / spacing.double()


def test_tanh_is_correctly_rounded_and_equals_torchs_almost_everywhere():
    x = torch.cat(
        [
            torch.randn(200_000, generator=torch.Generator().manual_seed(0)) * 3,
            torch.linspace(-12.0, 12.0, 200_001),
        ]
    )
    values = tanh(x)
    assert _ulps_from_exact(values, x).max() < 0.52  # torch's own is 0.51 on these
    assert (values == torch.tanh(x)).float().mean() > 0.995
    assert values.abs().max() <= 1.0


def test_tanh_keeps_torchs_edge_cases_and_shapes():
    x = torch.tensor([0.0, -0.0, 1e-30, -1e-40, float("inf"), -float("inf"), float("nan")])
    assert torch.equal(tanh(x)[:6], torch.tanh(x)[:6])
    assert torch.signbit(tanh(x)[1])
    assert tanh(x)[6].isnan()
    grid = torch.randn(6, 5, 4).transpose(0, 2)  # not contiguous
    assert torch.allclose(tanh(grid), torch.tanh(grid), rtol=0, atol=1.2e-7)
    wide = torch.randn(7, dtype=torch.float64)  # float64 goes to torch's
    assert torch.equal(tanh(wide), torch.tanh(wide))


def test_tanh_gradient_is_torchs_tanh_backward_at_its_output():
    x = torch.randn(64, 16, requires_grad=True)
    weights = torch.randn(64, 16)
    (tanh(x) * weights).sum().backward()
    y = tanh(x.detach())
    assert torch.equal(x.grad, torch.ops.aten.tanh_backward(weights, y))
    assert torch.allclose(x.grad, weights * (1 - torch.tanh(x.detach()) ** 2), atol=1e-6)


def test_linear_tanh_is_the_layer_bit_for_bit_with_its_gradients():
    """The fused layer against ``tanh(F.linear(...))``: the same outputs and gradients, for a
    batch of trajectories ``[T, B, in]`` as the history networks feed it."""
    generator = torch.Generator().manual_seed(3)
    x = torch.randn(50, 8, 43, generator=generator).requires_grad_()
    weight = (torch.randn(128, 43, generator=generator) * 0.2).requires_grad_()
    bias = (torch.randn(128, generator=generator) * 0.2).requires_grad_()
    cotangent = torch.randn(50, 8, 128, generator=generator)
    grads = []
    for layer in (lambda: linear_tanh(x, weight, bias), lambda: tanh(F.linear(x, weight, bias))):
        y = layer()
        grads.append((y.detach(), *torch.autograd.grad(y, (x, weight, bias), cotangent)))
    for fused, unfused in zip(*grads, strict=True):
        assert torch.equal(fused, unfused)
    with torch.no_grad():
        assert torch.equal(linear_tanh(x, weight, bias), grads[1][0])


@njit(error_model="numpy")  # no fastmath: each multiply and add rounded on its own
def _unfused_tanh(x: np.ndarray, out: np.ndarray) -> None:
    for i in range(x.size):
        out[i] = tanh_scalar(x[i])


def _tanh_kernel_differences(stride: int) -> int:
    """Float32 inputs in [0, 9.3] (every ``stride``-th one; the tanh is odd) where the kernel,
    whose multiply-adds fuse, rounds otherwise than the same fraction unfused."""
    end = int(np.array(9.3, dtype=np.float32).view(np.uint32))
    differences = 0
    for start in range(0, end, stride << 24):
        x = np.arange(start, min(start + (stride << 24), end), stride, dtype=np.uint32)
        x = x.view(np.float32)
        fused, unfused = np.empty_like(x), np.empty_like(x)
        _tanh_kernel(x, fused)
        _unfused_tanh(x, unfused)
        differences += int(np.count_nonzero(fused != unfused))
    return differences


def test_the_kernels_fused_multiply_adds_round_as_the_unfused_fraction():
    assert _tanh_kernel_differences(stride=97) == 0


@pytest.mark.slow
def test_the_kernels_fused_multiply_adds_round_as_the_unfused_fraction_on_every_float():
    assert _tanh_kernel_differences(stride=1) == 0
