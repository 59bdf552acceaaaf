"""`product`, the update's wide matrix products: ``torch.mm``'s floats on every path."""

import pytest
import torch

from swarmcomm.learn.accelerate.products import product


@pytest.mark.parametrize("inner, outer", [(11, 128), (16, 128), (2, 256), (128, 16), (1, 64)])
def test_a_product_is_torch_mm_bit_for_bit(inner, outer):
    g = torch.Generator().manual_seed(inner)
    pairs = torch.randn(4001, 43, generator=g)
    a = pairs[:, :inner] if inner <= 43 else torch.randn(4001, inner, generator=g)
    b = torch.randn(outer, inner, generator=g).t()  # a weight, transposed: a view
    expected = torch.mm(a, b)
    assert torch.equal(product(a, b), expected)
    out = torch.full((4001, outer), float("nan"))  # whatever the memory held before
    assert product(a, b, out=out) is out
    assert torch.equal(out, expected)
