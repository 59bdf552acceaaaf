import os
import signal
import subprocess
import sys
import time
import urllib.request

import pytest

from helpers import free_port


@pytest.mark.parametrize(
    "stop",
    [
        pytest.param(lambda pid: os.killpg(pid, signal.SIGINT), id="ctrl-c"),  # the whole group
        pytest.param(lambda pid: os.kill(pid, signal.SIGTERM), id="sigterm"),  # the command only
    ],
)
def test_platform_ui_serves_the_store_on_loopback(tmp_path, stop):
    port = free_port()
    env = {
        "SWARMCOMM_RESULTS": str(tmp_path / "results"),
        "MLFLOW_DISABLE_TELEMETRY": "true",
        "PATH": "/usr/bin:/bin",
    }
    server = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "ui", "--port", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 90
        status = None
        while time.time() < deadline and status != 200:
            time.sleep(1)
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=5) as r:
                    status = r.status
            except OSError:
                assert server.poll() is None, server.stderr.read().decode()[-2000:]
        assert status == 200
        assert (tmp_path / "results" / "mlflow.db").exists()
    finally:
        stop(server.pid)
        server.wait(timeout=30)
        time.sleep(2)
        leftovers = subprocess.run(["pgrep", "-f", f"--port {port}"], capture_output=True)
        if leftovers.stdout.strip():
            os.killpg(server.pid, signal.SIGKILL)
        assert not leftovers.stdout.strip(), "the UI left processes behind"
