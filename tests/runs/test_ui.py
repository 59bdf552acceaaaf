import os
import signal
import subprocess
import sys
import time
import urllib.request

import pytest

from devtools import CHROMIUM, Browser
from helpers import SHUTDOWN_S, free_port, interruptible
from swarmcomm.runs.tracking import experiment_id, open_store


@pytest.mark.parametrize(
    "stop",
    [
        pytest.param(lambda pid: os.killpg(pid, signal.SIGINT), id="ctrl-c"),  # the whole group
        pytest.param(  # the command only
            lambda pid: os.kill(pid, signal.SIGTERM), id="sigterm", marks=pytest.mark.slow
        ),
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
        preexec_fn=interruptible,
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
        server.wait(timeout=SHUTDOWN_S)
        time.sleep(2)
        leftovers = subprocess.run(["pgrep", "-f", f"--port {port}"], capture_output=True)
        if leftovers.stdout.strip():
            os.killpg(server.pid, signal.SIGKILL)
        assert not leftovers.stdout.strip(), "the UI left processes behind"


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")
def test_the_mlflow_browser_opens_a_sweep_on_its_runs_table(tmp_path):
    env = {
        "SWARMCOMM_RESULTS": str(tmp_path / "results"),
        "MLFLOW_DISABLE_TELEMETRY": "true",
        "PATH": "/usr/bin:/bin",
    }
    os.environ["SWARMCOMM_RESULTS"] = env["SWARMCOMM_RESULTS"]
    try:
        client = open_store()
        sweeps = experiment_id(client, "sweeps")
        parent = client.create_run(sweeps, run_name="sweep-demo", tags={"kind": "sweep"})
        child = {"mlflow.parentRunId": parent.info.run_id, "kind": "cell"}
        client.create_run(sweeps, run_name="edge-2d-h2-s0", tags=child)
    finally:
        del os.environ["SWARMCOMM_RESULTS"]
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "ui", "--port", str(port)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        start_new_session=True,
        preexec_fn=interruptible,
    )
    try:
        lines = [server.stdout.readline() for _ in range(3)]
        url = next(line.split(": ", 1)[1].strip() for line in lines if "sweeps:" in line)
        assert url.endswith(f"/#/experiments/{sweeps}?workflowType=machine_learning")
        browser = Browser()
        try:
            _, dom = browser.wait_for(url, "sweep-demo", deadline_s=150)
        finally:
            browser.close()
        assert "sweep-demo" in dom, dom[-2000:]  # the runs table, with the sweep's parent run
        assert "Send your first trace" not in dom
    finally:
        os.kill(server.pid, signal.SIGTERM)
        server.wait(timeout=SHUTDOWN_S)
