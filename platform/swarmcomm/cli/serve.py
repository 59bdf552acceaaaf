"""Run a server (MLflow's UI, Streamlit) as a child process and stop it with all it started."""

import contextlib
import os
import signal
import subprocess


def serve(command: list[str], env: dict[str, str] | None = None, grace_s: float = 10.0) -> int:
    """Run a server in its own process group until it exits or this process is stopped.

    Ctrl-C, SIGTERM and SIGHUP stop the whole group (the server and any workers it started):
    SIGTERM first, SIGKILL after ``grace_s``; nothing is left behind.
    """

    class Stopped(Exception):
        pass

    def on_signal(signum, frame) -> None:
        raise Stopped  # unwinds the wait below; the group is stopped outside the handler

    server = subprocess.Popen(command, env=env, start_new_session=True)
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, on_signal)
    try:
        return server.wait()
    except (KeyboardInterrupt, Stopped):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(server.pid, signal.SIGKILL)
            server.wait()
        return 0
