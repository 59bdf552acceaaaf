"""How the host allocator treats large, short-lived arrays: the update's tensors and the
simulator's per-step arrays.

A full-batch tensor of the update is tens of MiB (80,000 samples x 128 units x 4 bytes is 40
MiB); a step of 256 arenas makes arrays of a few MiB. glibc's malloc gives a block that large
its own ``mmap`` and returns it to the kernel on ``free``, so each such array costs a fresh page
fault for every 4 KiB it touches: an elementwise operation on a 40 MiB tensor ran 7x slower than
on reused memory, the whole update 15 % slower, and a step of link/2dsp at 256 arenas 30 %
slower. Keeping such blocks in the heap, and freed memory with the process, removes that and
leaves every number as it was. `SwarmEnv` and `Trainer` ask for it.
"""

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
KEEP_BELOW = 1 << 30  # bytes: blocks up to 1 GiB come from the heap and stay with the process


def keep_large_blocks() -> bool:
    """Make glibc serve blocks up to `KEEP_BELOW` from its heap and keep freed memory for
    reuse; returns whether it did (False where the C library is not glibc)."""
    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, KEEP_BELOW)) and bool(
        mallopt(_M_TRIM_THRESHOLD, KEEP_BELOW)
    )
