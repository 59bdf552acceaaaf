"""Wide matrix products on the CPU, into memory the caches do not hold.

The update's passes go through pieces of 4,096 rows, and their products that widen to the
first layer's 128 units (from the pairs' 11 dense columns, or back from the 16 embedding units)
write 2 MiB each, more than a core's L2 cache holds, into memory freshly taken from the heap.
For ``C = A B`` (``beta = 0``, what ``torch.mm`` asks for) MKL first scales ``C`` by zero in a
pass of its own, then accumulates the product into it; with so few terms per element that
pass is a large part of the work. Zeroing ``C`` with torch and asking for ``C = C + A B``
(``beta = 1``, ``addmm_``) gives the same sums (``0 + s`` is ``s``) and took 0.6-0.65x the
time on an AMD EPYC with AVX-512 (`benchmarks/wide_products.py`). Narrower products gain
nothing that way, and a product with one term per element lost.
"""

import torch

WIDE = 128
"""Outputs at least this wide take the zeroed, accumulating path."""


def product(a: torch.Tensor, b: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """``a @ b`` for ``a`` ``[n, k]``, ``b`` ``[k, m]``, into ``out`` (``[n, m]``) if given:
    ``torch.mm``'s floats. On the CPU a product at least `WIDE` wide with two terms or more per
    element is accumulated into zeroed memory; on a GPU that would be two kernels for one."""
    if a.device.type != "cpu" or b.shape[1] < WIDE or a.shape[1] < 2:
        return torch.mm(a, b) if out is None else torch.mm(a, b, out=out)
    out = a.new_empty(a.shape[0], b.shape[1]) if out is None else out
    return out.zero_().addmm_(a, b)
