"""The networks' tanh on the CPU as a compiled kernel.

torch's CPU tanh costs 1-3 ns an element, depending on the processor (2.5 ns on an AMD EPYC
with AVX-512, where its sigmoid costs 0.25): on such a core the tanh layers were two-fifths of
the value fit. This kernel takes 0.6 ns there. It evaluates Lambert's continued fraction for
tanh, cut after 13 terms, as one rational function ``x P(x^2) / Q(x^2)`` in float64 (P and Q
have positive coefficients, so nothing cancels) and rounds it to float32: within 4.5e-9 of tanh
on ``|x| <= 9.2``, where it is clamped (beyond, tanh rounds to +-1 in float32). Its results are
correctly rounded to about 0.5 ulp, as torch's are, and equal to torch's on all but about
0.1 % of elements, which differ by one ulp.

`tanh` is a drop-in for ``torch.tanh`` with autograd: its backward is torch's own
``tanh_backward``; `linear_tanh` is a layer ``tanh(x W^T + b)`` that adds the bias in the same
pass. Tensors that are not float32 on the CPU (float64 references, a GPU) go to torch's own.
"""

import numpy as np
import torch
import torch.nn.functional as F
from numba import njit
from numpy.polynomial import polynomial

TERMS = 13
"""Terms of the continued fraction ``x / (1 + x^2 / (3 + x^2 / (5 + ...)))`` kept."""
CLAMP = 9.2
"""Inputs are clamped to ``[-CLAMP, CLAMP]``: tanh(9.2) rounds to 1 in float32."""


def continued_fraction_coefficients(terms: int = TERMS) -> tuple[np.ndarray, np.ndarray]:
    """``P``, ``Q`` (lowest power first, ``Q[0] = 1``) with ``tanh x ~ x P(x^2) / Q(x^2)``.

    The fraction's tail ``(2k + 1) + s / (N / D)`` is ``((2k + 1) N + s D) / N`` in
    ``s = x^2``, folded from the innermost term out.
    """
    numerator, denominator = np.array([2.0 * terms + 1.0]), np.array([1.0])
    for k in range(terms - 1, -1, -1):
        numerator, denominator = (
            polynomial.polyadd((2 * k + 1) * numerator, polynomial.polymulx(denominator)),
            numerator,
        )
    return denominator / numerator[0], numerator / numerator[0]


_P, _Q = continued_fraction_coefficients()
_P0, _P1, _P2, _P3, _P4, _P5, _P6 = _P  # globals: numba compiles them in as constants
_Q0, _Q1, _Q2, _Q3, _Q4, _Q5, _Q6, _Q7 = _Q


@njit(inline="always")
def tanh_scalar(x: np.float32) -> np.float32:
    v = np.float64(x)
    v = CLAMP if v > CLAMP else v  # NaN passes through both
    v = -CLAMP if v < -CLAMP else v
    s = v * v
    p = (((((_P6 * s + _P5) * s + _P4) * s + _P3) * s + _P2) * s + _P1) * s + _P0
    q = ((((((_Q7 * s + _Q6) * s + _Q5) * s + _Q4) * s + _Q3) * s + _Q2) * s + _Q1) * s + _Q0
    return np.float32(v * p / q)


# The loops vectorize (8 float64 lanes with AVX-512) given error_model="numpy" (no
# zero-division check) and an ``out`` apart from the inputs: where they overlap, LLVM's run-time
# check falls back to a scalar loop, 7x slower. So the kernels never work in place. fastmath
# "contract" lets the polynomials' multiply-adds fuse (0.85x the time); rounded to float32, the
# result is the unfused one's for every float32 input (tests/learn/test_tanh.py checks them all).
@njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _tanh_kernel(x: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = tanh(x[i])`` for flat float32 arrays."""
    for i in range(x.size):
        out[i] = tanh_scalar(x[i])


@njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _bias_tanh_kernel(z: np.ndarray, bias: np.ndarray, out: np.ndarray) -> None:
    """``out[i, j] = tanh(z[i, j] + bias[j])`` (the sum in float32) for ``[n, m]`` float32
    arrays and bias ``[m]``."""
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            out[i, j] = tanh_scalar(z[i, j] + bias[j])


def _kernel_applies(x: torch.Tensor) -> bool:
    return x.device.type == "cpu" and x.dtype == torch.float32


def _tanh_of_tensor(x: torch.Tensor) -> torch.Tensor:
    """The kernel on a float32 CPU tensor, into a new contiguous one of its shape."""
    x = x.detach().contiguous()
    out = torch.empty_like(x)
    _tanh_kernel(x.numpy().reshape(-1), out.numpy().reshape(-1))
    return out


def _bias_tanh_of(
    z: torch.Tensor, bias: torch.Tensor, out: torch.Tensor | None = None
) -> torch.Tensor:
    """``tanh(z + bias)`` by the kernel, ``z`` ``[n, m]`` contiguous, into ``out`` (contiguous,
    apart from ``z``; None: a new tensor)."""
    out = torch.empty_like(z) if out is None else out
    _bias_tanh_kernel(z.detach().numpy(), bias.detach().contiguous().numpy(), out.numpy())
    return out


class _Tanh(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:
        y = _tanh_of_tensor(x)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        (y,) = ctx.saved_tensors
        return torch.ops.aten.tanh_backward(grad, y)


def tanh(x: torch.Tensor) -> torch.Tensor:
    """``torch.tanh``, through the kernel for float32 on the CPU (autograd included)."""
    if not _kernel_applies(x):
        return torch.tanh(x)
    if torch.is_grad_enabled() and x.requires_grad:
        return _Tanh.apply(x)
    return _tanh_of_tensor(x)


class _BiasTanh(torch.autograd.Function):
    """``tanh(z + bias)`` for a product ``z`` ``[n, m]``; the gradients are those of
    ``tanh(addmm(bias, ...))``: torch's ``tanh_backward``, and its sum over rows for the bias."""

    @staticmethod
    def forward(ctx, z: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        y = _bias_tanh_of(z, bias)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        (y,) = ctx.saved_tensors
        grad_z = torch.ops.aten.tanh_backward(grad, y)
        return grad_z, grad_z.sum(0) if ctx.needs_input_grad[1] else None


def linear_tanh(
    x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, out: torch.Tensor | None = None
) -> torch.Tensor:
    """``tanh(F.linear(x, weight, bias))`` ``[..., in] -> [..., out]``, the same floats.

    On the CPU (float32, ``x`` of two dimensions or more) the product is taken without its bias
    and the kernel adds the bias as it takes the tanh, in one pass, where torch's ``addmm``
    first copies the bias into every row of its output. A product plus its bias in float32 is
    ``addmm``'s result bit for bit. ``out`` (``[n, out]``, contiguous; without autograd only)
    receives the result instead of a new tensor.
    """
    if not _kernel_applies(x) or x.dim() < 2:
        y = tanh(F.linear(x, weight, bias))
        return y if out is None else out.copy_(y)
    z = x.reshape(-1, x.shape[-1]).mm(weight.t())
    if torch.is_grad_enabled() and (z.requires_grad or bias.requires_grad):
        if out is not None:
            raise ValueError("linear_tanh writes into out only without autograd")
        y = _BiasTanh.apply(z, bias)
    else:
        y = _bias_tanh_of(z, bias, out)
    return y.view(*x.shape[:-1], weight.shape[0])
