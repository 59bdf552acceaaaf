"""Is the process behind a record still alive? Host, process id and heartbeat tags.

A training run and a sweep's claim on a cell both say who holds them: the host, the process id
and a heartbeat (seconds since the epoch, refreshed while they work). A holder on this host is
alive while its process exists, which is known at once; a holder on another host is alive
while its heartbeat is fresh, which takes `stale_after_s()` to find out (2 minutes unless
``SWARMCOMM_STALE_AFTER_S`` says otherwise: the same on every host of a store). Hosts' clocks
must agree to well within that.
"""

import os
import socket
import time

from swarmcomm.runs.patience import store_back_at

HEARTBEAT_TAG = "heartbeat"
HOST_TAG, PID_TAG = "worker_host", "worker_pid"
STALE_AFTER_S = 120.0  # by default, a holder silent for this long is gone
STALE_AFTER_ENV = "SWARMCOMM_STALE_AFTER_S"


def stale_after_s() -> float:
    """Seconds of silence after which a holder on another host counts as gone.

    ``SWARMCOMM_STALE_AFTER_S`` sets it (at least 8 s; every host of a store must use the same
    value): shorter means faster takeover after a host dies, and a longer pause (a swapping
    machine, a slow iteration) taken for a death. Launchers refresh their heartbeat 8 times per
    this time (`heartbeat_every_s`); training runs refresh theirs every iteration.
    """
    raw = os.environ.get(STALE_AFTER_ENV, "")
    try:
        value = float(raw) if raw else STALE_AFTER_S
    except ValueError:
        raise ValueError(f"{STALE_AFTER_ENV}={raw!r} is not a number of seconds") from None
    if value < 8.0:
        raise ValueError(f"{STALE_AFTER_ENV}={raw!r}: at least 8 s")
    return value


def heartbeat_every_s() -> float:
    """How often a launcher refreshes its heartbeats: an eighth of `stale_after_s`."""
    return stale_after_s() / 8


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
    silent_since = max(heartbeat, store_back_at())  # no heartbeat reached an away store
    return now - silent_since <= stale_after_s() and not process_gone(tags)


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
