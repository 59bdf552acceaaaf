"""Stopping cleanly on a signal: SIGTERM (``docker stop``, a scheduler's time limit, a
preemption) or SIGINT (Ctrl-C).

A process that trains calls `install` once, in its main thread. The first signal only notes a
stop; the training stops at its next stop point (`check`: after every simulation step, between
the update's phases and after the store's writes), at most one update phase later (about a
second on one core at the paper budget). The handler never raises itself: an exception raised
at an arbitrary point of torch or numba code can come out as another error (a ``SystemError``)
or leave torch's grad mode off for the rest of the process. A second signal ends the process
at once. A sweep's launcher only notes the request and stops its workers itself
(`swarmcomm.runs.sweep`).
"""

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator

SIGNALS = (signal.SIGTERM, signal.SIGINT)
STOPPED_BY_TAG = "stopped_by"  # on a run a signal stopped: the signal's name


class SignalStop(Exception):
    """A stop asked for by a signal; ``exit_code`` is the shell's 128 + the signal number."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.name = signal.Signals(signum).name
        self.exit_code = 128 + signum
        self.hint = "run the same command to continue"  # what the user does next
        super().__init__(f"stopped by {self.name}")

    def __reduce__(self):  # raised in a worker process, re-raised in its launcher
        return (SignalStop, (self.signum,))


_requested: list[int] = []  # the signals received, in order


def install(at_second: Callable[[int], None] | None = None) -> None:
    """Handle SIGTERM and SIGINT in this process from now on: the first asks for a stop, the
    second calls ``at_second(signum)`` (default: exit at once with 128 + signum)."""
    _requested.clear()

    def handler(signum: int, frame) -> None:
        _requested.append(signum)
        if len(_requested) > 1:
            (at_second or _exit_now)(signum)

    for signum in SIGNALS:
        signal.signal(signum, handler)


@contextlib.contextmanager
def handling(at_second: Callable[[int], None] | None = None) -> Iterator[None]:
    """`install` for a stretch of a program (the handlers before are restored after); in a
    thread other than the main one, where signals cannot be handled, it does nothing.

    A stop asked for before the stretch (a worker signalled between two cells) carries into
    it; one asked for during it ends with it (a worker's next cell starts without it).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {signum: signal.getsignal(signum) for signum in SIGNALS}
    pending = list(_requested)
    install(at_second)
    _requested.extend(pending)
    try:
        yield
    finally:
        for signum, old in before.items():
            signal.signal(signum, old)
        _requested.clear()


def _exit_now(signum: int) -> None:
    os._exit(128 + signum)


def ignore(signum: int) -> None:
    """``at_second`` for a worker process: a terminal's Ctrl-C reaches it and its parent, which
    passes the stop on too; the two are one stop (the parent ends it if need be)."""


def requested() -> int | None:
    """The signal that asked for a stop, if one did."""
    return _requested[0] if _requested else None


def check() -> None:
    """Raise `SignalStop` if a stop was asked for."""
    if _requested:
        raise SignalStop(_requested[0])
