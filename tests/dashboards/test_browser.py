"""The dashboard in a real browser: a real Streamlit server and headless Chromium."""

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from helpers import free_port

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ROOT = Path(__file__).resolve().parents[2]
FLAGS = [
    "--headless=old",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1400,900",
    "--virtual-time-budget=20000",
]

pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)"
)


@pytest.fixture
def dashboard(filled_store):
    port = free_port()
    env = {
        **os.environ,
        "SWARMCOMM_RESULTS": str(filled_store / "results"),
        "MLFLOW_DISABLE_TELEMETRY": "true",
    }
    server = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "dashboard", "--port", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health") as r:
                    if r.read() == b"ok":
                        break
            except OSError:
                assert server.poll() is None, server.stderr.read().decode()[-2000:]
                time.sleep(1)
        yield f"http://127.0.0.1:{port}"
    finally:
        os.killpg(server.pid, signal.SIGINT)
        server.wait(timeout=30)


def chromium(*args: str) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
            capture_output=True,
            text=True,
            timeout=180,
        )


def test_learning_curves_render_in_a_real_browser(dashboard):
    url = f"{dashboard}/?page=Learning+curves&sweep=smoke"
    # The first visit runs the app's imports in the server, which can outlast the browser's
    # virtual time budget; the page is then served at once.
    for _ in range(8):
        dom = chromium("--dump-dom", url).stdout
        if "js-plotly-plot" in dom:
            break
        time.sleep(5)
    text = " ".join(dom.split("<")[i].split(">")[-1] for i in range(len(dom.split("<"))))
    assert "js-plotly-plot" in dom, f"no plotly chart in the page: {text[-1500:]}"
    assert "scatterlayer" in dom and "(n=2)" in dom  # traces drawn, seeds in the legend
    shots = ROOT / "results" / "screenshots"
    shots.mkdir(parents=True, exist_ok=True)
    path = shots / "learning-curves.png"
    for _ in range(8):  # each visit is a new session: under load its first render may be late
        chromium(f"--screenshot={path}", url)
        pixels = np.asarray(Image.open(path).convert("RGB"))
        if not_blank(pixels):
            break
        time.sleep(5)
    assert pixels.shape[:2] == (900, 1400)
    assert not_blank(pixels), "the screenshot is blank"


def not_blank(pixels: np.ndarray) -> bool:
    """A rendered chart has many colours; the loading skeleton has a handful of greys."""
    return len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50 and pixels.std() > 10
