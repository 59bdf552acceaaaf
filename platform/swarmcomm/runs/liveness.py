"""Is the process behind a record still alive? Host, process id and heartbeat tags.

A training run and a sweep's claim on a cell both say who holds them: the host, the process id
and a heartbeat (seconds since the epoch, refreshed while they work). A holder on this host is
alive while its process exists, which is known at once; a holder on another host is alive
while its heartbeat is fresh, which takes `STALE_AFTER_S` to find out. Hosts' clocks must agree
to well within that.
"""

import os
import socket
import time

HEARTBEAT_TAG = "heartbeat"
HOST_TAG, PID_TAG = "worker_host", "worker_pid"
STALE_AFTER_S = 120.0  # a holder silent for this long is gone


def holder_tags() -> dict[str, str]:
    """Who holds a record: this host and process, and a fresh heartbeat."""
    return {
        HOST_TAG: socket.gethostname(),
        PID_TAG: str(os.getpid()),
        HEARTBEAT_TAG: f"{time.time():.3f}",
    }


def holder_alive(tags: dict[str, str], start_time_ms: int, now: float) -> bool:
    """Is the holder named by ``tags`` alive (``start_time_ms``: when the record was made, the
    heartbeat of a record without one)?"""
    heartbeat = float(tags.get(HEARTBEAT_TAG, start_time_ms / 1000))
    return now - heartbeat <= STALE_AFTER_S and not process_gone(tags)


def process_gone(tags: dict[str, str]) -> bool:
    """Was the holder a process of this host that no longer exists?"""
    if tags.get(HOST_TAG) != socket.gethostname() or not tags.get(PID_TAG, "").isdigit():
        return False
    try:
        os.kill(int(tags[PID_TAG]), 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, someone else's
        return False
    return False


def holder_name(tags: dict[str, str]) -> str:
    """``HOST pid PID``, for messages."""
    return f"{tags.get(HOST_TAG, '?')} pid {tags.get(PID_TAG, '?')}"
