"""The hidden layers' matrix products on the CPU by oneDNN, where MKL is slow.

torch multiplies float32 matrices on the CPU with MKL. For the update's thin products (a few
thousand rows by 16 to 128 columns, contractions of 16 to 128) MKL packs both operands and
zeroes its output in passes of their own; on an AMD EPYC that costs as much as the product.
oneDNN (inside torch as ``torch.ops.mkldnn``) takes them in 0.6x to 0.8x of MKL's time. On the
processors measured its results are MKL's bit for bit where the contraction is shorter than
`MAX_CONTRACTION` and the product has at least `MIN_COLUMNS` columns: both sum each output's
terms in order, one fused multiply-add at a time. Longer contractions are blocked differently
and round differently, and MKL treats thin outputs (a network's one or two outputs) in a path
of its own, so those stay with MKL, as do products of fewer than `MIN_ROWS` rows (oneDNN's
20 us a call outweigh its gain there) and everything that is not float32 on the CPU.

These functions take no part in autograd: `swarmcomm.learn.tanh.linear_tanh`, the hidden
layers' function, differentiates itself with them, as torch's ``mm`` backward would (`times`
for the input's gradient, `weight_gradient` for the weight's).
"""

import torch

MIN_ROWS = 1024
"""Products of fewer rows stay with MKL."""
MIN_COLUMNS = 16
"""Products with fewer output columns stay with MKL."""
MAX_CONTRACTION = 256
"""Products summing this many terms per output or more stay with MKL."""

_linear_pointwise = getattr(torch.ops.mkldnn, "_linear_pointwise", None)
ONEDNN = torch.backends.mkldnn.is_available() and _linear_pointwise is not None
"""Whether this torch has oneDNN's linear (CPU builds for x86 and ARM do)."""


def _by_onednn(x: torch.Tensor, columns: int) -> bool:
    """Whether ``x`` ``[M, K]`` times a ``[K, columns]`` matrix goes to oneDNN."""
    return (
        ONEDNN
        and x.device.type == "cpu"
        and x.dtype == torch.float32
        and x.dim() == 2
        and x.shape[0] >= MIN_ROWS
        and columns >= MIN_COLUMNS
        and x.shape[1] < MAX_CONTRACTION
    )


def times(x: torch.Tensor, matrix: torch.Tensor) -> torch.Tensor:
    """``x @ matrix`` for ``x`` ``[M, K]`` and ``matrix`` ``[K, N]``, without autograd."""
    if _by_onednn(x, matrix.shape[1]):
        return _linear_pointwise(x, matrix.t().contiguous(), None, "none", [], "")
    return x.mm(matrix)


def weight_gradient(grad: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """A layer's weight gradient ``g^T x`` ``[N, K]`` for output gradients ``g`` ``[M, N]`` and
    inputs ``x`` ``[M, K]`` (MKL's, as torch's ``mm`` backward takes it). Where ``K`` is not a
    multiple of 16 floats (a pair encoder's input, 43 floats for edge/2d) MKL is up to 1.4x
    faster at the transposed product ``(x^T g)^T``, whose rows are whole cache lines; it sums
    the same terms in the same order, so the floats are the same."""
    if x.shape[1] % 16 and x.device.type == "cpu":
        return x.t().mm(grad).t()
    return grad.t().mm(x)


def add_times_transposed_(out: torch.Tensor, x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """``out += x W^T`` in place (``out.addmm_(x, W.t())``), without autograd."""
    if _by_onednn(x, weight.shape[0]):
        return out.add_(times_transposed(x, weight))
    return out.addmm_(x, weight.t())


def linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``F.linear(x, W, b)`` for ``x`` ``[M, K]``, without autograd (the bias added as
    ``addmm`` adds it)."""
    if _by_onednn(x, weight.shape[0]):
        return _linear_pointwise(x, weight, bias, "none", [], "")
    return torch.nn.functional.linear(x, weight, bias)


def times_transposed(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """``x.mm(weight.t())`` for ``x`` ``[M, K]`` and ``weight`` ``[N, K]``, without autograd, by
    oneDNN where it gives MKL's floats faster (see the module's docstring)."""
    if _by_onednn(x, weight.shape[0]):
        return _linear_pointwise(x, weight, None, "none", [], "")
    return x.mm(weight.t())
