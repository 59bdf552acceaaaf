"""``torch.mm`` against `swarmcomm.learn.accelerate.products.product` on the update's product
shapes, with outputs that the caches do not hold, on one core.

    python benchmarks/wide_products.py [--rows 4096] [--rounds 25]

The update's passes take pieces of 4,096 rows; each product here writes a piece's output into
one of enough buffers (80 MB in all) that it comes from memory, as a fresh block of the heap
does in the update. The two take turns, round after round; each line gives the medians and
the median of the rounds' ratios (product / torch.mm), and whether the two are equal bit for
bit. ``product`` takes the zeroed, accumulating path only for outputs at least
`products.WIDE` wide: the narrower shapes show that it leaves them as they were.
"""

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import statistics  # noqa: E402
import time  # noqa: E402

import torch  # noqa: E402

from swarmcomm.host_memory import keep_large_blocks  # noqa: E402
from swarmcomm.learn.accelerate.products import product  # noqa: E402

SHAPES = {  # name -> (inner, outer) of a product [rows, inner] x [inner, outer]
    "pairs' dense columns -> 128 (11 -> 128)": (11, 128),
    "embedding -> 128, input gradient (16 -> 128)": (16, 128),
    "128 -> 16": (128, 16),
    "head 32 -> 64": (32, 64),
    "head input gradient (64 -> 32)": (64, 32),
    "output's gradient (1 -> 64)": (1, 64),
}
COLD_BYTES = 80_000_000


def operands(rows: int, inner: int, outer: int) -> tuple[torch.Tensor, torch.Tensor]:
    """As in the update: the 11 dense columns are a view of the 43 columns of a pair."""
    g = torch.Generator().manual_seed(0)
    if inner == 11:
        a = torch.rand(rows, 43, generator=g)[:, :inner]
        return a, torch.randn(outer, 43, generator=g)[:, :inner].t()
    return torch.rand(rows, inner, generator=g), torch.randn(inner, outer, generator=g)


def timed(fn, buffers: list[torch.Tensor], repeats: int) -> float:
    start = time.perf_counter()
    for i in range(repeats):
        fn(buffers[i % len(buffers)])
    return (time.perf_counter() - start) / repeats


def compare(
    a: torch.Tensor, b: torch.Tensor, buffers: list[torch.Tensor], rounds: int, repeats: int
) -> tuple[float, float, float]:
    """Median seconds of ``torch.mm`` and of `product`, and the median of their ratios."""
    mm_times, product_times = [], []
    for _ in range(rounds):
        mm_times.append(timed(lambda out: torch.mm(a, b, out=out), buffers, repeats))
        product_times.append(timed(lambda out: product(a, b, out=out), buffers, repeats))
    ratio = statistics.median(p / m for p, m in zip(product_times, mm_times, strict=True))
    return statistics.median(mm_times), statistics.median(product_times), ratio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=4096)
    parser.add_argument("--rounds", type=int, default=25)
    parser.add_argument("--repeats", type=int, default=40)
    args = parser.parse_args()
    torch.set_num_threads(1)
    keep_large_blocks()
    print(f"[{args.rows}, k] x [k, m], outputs from memory; product / torch.mm, median of rounds")
    for name, (inner, outer) in SHAPES.items():
        a, b = operands(args.rows, inner, outer)
        count = max(8, COLD_BYTES // (args.rows * outer * 4))
        buffers = [torch.empty(args.rows, outer) for _ in range(count)]
        equal = torch.equal(product(a, b), torch.mm(a, b))
        mm_time, product_time, ratio = compare(a, b, buffers, args.rounds, args.repeats)
        print(
            f"  {name:46s} torch.mm {mm_time * 1e6:6.0f} us  product {product_time * 1e6:6.0f} us  "
            f"{ratio:.2f}x  {'equal' if equal else 'DIFFERENT'}"
        )


if __name__ == "__main__":
    main()
