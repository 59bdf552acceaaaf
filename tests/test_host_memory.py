"""The tuning of the host allocator for large short-lived arrays (host_memory)."""

import subprocess
import sys

import pytest


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_the_trainer_serves_large_tensors_from_the_heap_not_from_fresh_mappings():
    """By default every 40 MiB tensor of the update is a fresh mmap, faulted in page by page."""
    script = """
import ctypes, sys, torch
class Info(ctypes.Structure):  # glibc's struct mallinfo2
    names = "arena ordblks smblks hblks hblkhd usmblks fsmblks uordblks fordblks keepcost"
    _fields_ = [(name, ctypes.c_size_t) for name in names.split()]
libc = ctypes.CDLL("libc.so.6")
libc.mallinfo2.restype = Info
if sys.argv[1] == "keep":
    from swarmcomm.host_memory import keep_large_blocks
    assert keep_large_blocks()
y = torch.ones(10_000_000)
print(libc.mallinfo2().hblkhd)  # bytes in blocks of their own mmap
"""

    def mapped_bytes(mode: str) -> int:
        done = subprocess.run(
            [sys.executable, "-c", script, mode], capture_output=True, text=True, check=True
        )
        return int(done.stdout)

    assert mapped_bytes("default") >= 40_000_000
    assert mapped_bytes("keep") < 40_000_000
