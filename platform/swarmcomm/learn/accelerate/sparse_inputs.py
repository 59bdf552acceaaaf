"""The first layer's products on inputs that are mostly zeros, by compiled kernels.

A robot's pair is its previous action and IR readings (a few columns, never zero) followed by
the protocol's neighbour histograms, whose bins are nearly all empty: on edge/2d about one in
twenty-five holds a neighbour, on link/2dsp fewer. The first layer (``D -> 128``) is most of
the networks' arithmetic, and most of it multiplies those zeros.

`SplitRows` sees such an input ``x`` ``[n, D]`` as its dense leading columns ``x[:, :p]`` and
a mostly-zero rest, which the kernels scan row by row:

- ``x W^T + b`` (`SplitRows.linear`, with the tanh or without) is the dense
  columns' product by the BLAS, continued in column order for the row's non-zero entries by
  a kernel, then the bias. The BLAS sums a product's terms one after another with fused
  multiply-adds, as the kernel does (`tests/learn/test_sparse_inputs.py` checks it on these
  shapes), and a zero term leaves such a sum as it is: the result is ``addmm``'s bit for bit.
- the weight's gradient ``x^T g`` (`SplitRows.add_weight_gradient_t`) is the dense columns' by
  the BLAS and the rest's by a kernel that adds each non-zero entry's row of ``g`` in turn:
  the same sum in another order, so it differs from the dense product's in rounding.

`split_rows` decides whether an input is sparse enough for this to pay.
"""

import numpy as np
import torch
from numba import njit

from swarmcomm.learn.accelerate.products import product
from swarmcomm.learn.accelerate.tanh import tanh_scalar

DENSE_COLUMN = 0.5
"""A leading column with at least this fraction of non-zero entries is taken as dense."""
MAX_SPARSE_DENSITY = 0.25
"""The rest is taken sparse only if at most this fraction of its entries is non-zero."""


class SplitRows:
    """An input ``x`` ``[n, D]`` (float32, contiguous, on the CPU) seen as dense leading
    columns ``x[:, :split]`` and a mostly-zero rest, which the kernels scan row by row."""

    def __init__(self, x: torch.Tensor, split: int) -> None:
        self.x, self.split = x, split
        self.columns = x.shape[1]

    def rows(self, start: int, stop: int) -> "SplitRows":
        """Rows ``start:stop`` (a view)."""
        return SplitRows(self.x[start:stop], self.split)

    def linear(
        self,
        weight: torch.Tensor,
        bias: torch.Tensor,
        out: torch.Tensor | None = None,
        with_tanh: bool = False,
    ) -> torch.Tensor:
        """``x W^T + b`` ``[n, out]`` (``addmm``'s floats), or its tanh (`linear_tanh`'s);
        ``out``, contiguous, receives it."""
        dense, dense_weight = self.x[:, : self.split], weight.detach()[:, : self.split]
        z = product(dense, dense_weight.t(), out=out)
        weight_t = weight.detach().t().contiguous()  # [D, out]: a column's weights side by side
        _add_sparse_rows_bias(
            z.numpy(), self.x.numpy(), self.split, weight_t.numpy(),
            bias.detach().contiguous().numpy(), with_tanh,
        )  # fmt: skip
        return z

    def add_weight_gradient_t(self, total_t: torch.Tensor, g: torch.Tensor) -> None:
        """``total_t += x^T g``: the weight's gradient transposed, ``total_t`` ``[D, out]``
        contiguous, for ``g`` ``[n, out]`` (the BLAS is fastest on this layout)."""
        total_t[: self.split].addmm_(self.x[:, : self.split].t(), g)
        _add_sparse_outer(total_t.numpy(), self.x.numpy(), self.split, g.contiguous().numpy())


def split_rows(x: torch.Tensor) -> SplitRows | None:
    """``x`` ``[n, D]`` as `SplitRows` if it is a contiguous float32 CPU tensor whose columns
    after its dense leading ones (those with at least `DENSE_COLUMN` non-zero entries) hold at
    most `MAX_SPARSE_DENSITY` non-zero entries; None otherwise (take the dense products)."""
    if x.device.type != "cpu" or x.dtype != torch.float32 or x.dim() != 2 or x.shape[0] == 0:
        return None
    if not x.is_contiguous():
        return None
    split = _split_column(x.numpy(), DENSE_COLUMN, MAX_SPARSE_DENSITY)
    return None if split < 0 else SplitRows(x, split)


@njit(cache=True)
def _split_column(x: np.ndarray, dense_column: float, max_sparse_density: float) -> int:
    """The first column after the leading ones with at least ``dense_column`` non-zero
    entries, or -1 if there is none or the rest holds more than ``max_sparse_density``."""
    n, m = x.shape
    counts = np.zeros(m, dtype=np.int64)
    for i in range(n):
        for j in range(m):
            counts[j] += x[i, j] != 0
    split = 0
    while split < m and counts[split] >= dense_column * n:
        split += 1
    if split == m or counts[split:].sum() > max_sparse_density * n * (m - split):
        return -1
    return split


# fastmath "contract" only: a * b + c becomes one fused multiply-add, as in the BLAS's sums;
# no reordering. error_model="numpy" lets the loops vectorize (no zero-division checks).
@njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _add_sparse_rows_bias(z, x, split, weight_t, bias, with_tanh) -> None:
    """``z[i] = (z[i] + sum_k x[i, k] weight_t[k]) + bias`` over ``k >= split`` with
    ``x[i, k] != 0``, in column order, in place; then the tanh ``with_tanh``."""
    width = z.shape[1]
    for i in range(z.shape[0]):
        for k in range(split, x.shape[1]):
            v = x[i, k]
            if v != 0:
                for j in range(width):
                    z[i, j] = z[i, j] + v * weight_t[k, j]
        if with_tanh:
            for j in range(width):
                z[i, j] = tanh_scalar(z[i, j] + bias[j])
        else:
            for j in range(width):
                z[i, j] = z[i, j] + bias[j]


@njit(cache=True, fastmath={"contract"}, error_model="numpy")
def _add_sparse_outer(total_t, x, split, g) -> None:
    """``total_t[k] += x[i, k] g[i]`` for ``k >= split`` and ``x[i, k] != 0``, row by row."""
    width = g.shape[1]
    for i in range(g.shape[0]):
        for k in range(split, x.shape[1]):
            v = x[i, k]
            if v != 0:
                for j in range(width):
                    total_t[k, j] = total_t[k, j] + v * g[i, j]
