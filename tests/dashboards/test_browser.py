"""The dashboard in a real browser: a real Streamlit server and headless Chromium."""

import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from devtools import CHROMIUM
from helpers import SHUTDOWN_S, free_port, interruptible

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)"
)


@pytest.fixture
def dashboard(filled_store):
    yield from serve_dashboard(filled_store)


def serve_dashboard(store):
    port = free_port()
    env = {
        **os.environ,
        "SWARMCOMM_RESULTS": str(store / "results"),
        "MLFLOW_DISABLE_TELEMETRY": "true",
    }
    server = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "dashboard", "--port", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=interruptible,
    )
    try:
        wait_healthy(port, server)
        yield f"http://127.0.0.1:{port}"
    finally:
        # These tests are about what the browser shows; Ctrl-C itself is tested in test_ui.py.
        os.killpg(server.pid, signal.SIGINT)
        try:
            server.wait(timeout=SHUTDOWN_S)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait(timeout=SHUTDOWN_S)


def wait_healthy(port: int, server: subprocess.Popen, deadline_s: float = 120) -> None:
    deadline = time.time() + deadline_s
    while time.time() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health") as r:
                if r.read() == b"ok":
                    return
        except OSError:
            assert server.poll() is None, "the dashboard server exited"
            time.sleep(0.5)
    raise AssertionError("the dashboard never answered its health check")


def test_learning_curves_render_in_a_real_browser(dashboard):
    from devtools import Browser

    url = f"{dashboard}/?page=Learning+curves&sweep=smoke"
    shots = ROOT / "results" / "screenshots"
    shots.mkdir(parents=True, exist_ok=True)
    path = shots / "learning-curves.png"
    browser = Browser()
    try:  # one deadline for the first visit: the server's first script run, then the chart
        seconds, dom = browser.wait_for(url, "scatterlayer", deadline_s=150, screenshot=path)
    finally:
        browser.close()
    assert seconds == seconds, "no plotly traces drawn in the page before the deadline"
    assert "js-plotly-plot" in dom and "(n=2)" in dom  # traces drawn, seeds in the legend
    assert "stAppDeployButton" not in dom and ">Deploy<" not in dom  # a local app: no Deploy
    pixels = np.asarray(Image.open(path).convert("RGB"))
    assert pixels.shape[:2] == (900, 1400)
    assert not_blank(pixels), "the screenshot is blank"


def not_blank(pixels: np.ndarray) -> bool:
    """A rendered chart has many colours; the loading skeleton has a handful of greys."""
    return len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50 and pixels.std() > 10


@pytest.fixture
def live_store(tmp_path):
    """The smoke sweep recorded, one of its cells RUNNING with 3 iterations, the rest pending."""
    from mlflow.entities import Metric

    from swarmcomm.runs.cell_states import SWEEP_EXPERIMENT
    from swarmcomm.runs.invocations import record_invocation
    from swarmcomm.runs.registry import load_sweep
    from swarmcomm.runs.tracking import experiment_id, open_store

    client = open_store(f"sqlite:///{tmp_path / 'results' / 'mlflow.db'}")
    sweep = load_sweep("smoke")
    parent = record_invocation(client, SWEEP_EXPERIMENT, sweep)
    cell = sweep.cells[0]
    tags = {"kind": "cell", "run_key": cell.key, "mlflow.parentRunId": parent}
    run_id = client.create_run(experiment_id(client, SWEEP_EXPERIMENT), tags=tags).info.run_id

    def log(steps) -> None:
        now = int(time.time() * 1000)
        points = [Metric(m, float(s), now, s) for s in steps for m in ("return_mean", "env_steps")]
        client.log_batch(run_id, metrics=points)

    log(range(1, 4))
    return tmp_path, log


def test_a_live_page_shows_new_iterations_without_a_reload(live_store):
    from devtools import Browser

    root, log = live_store
    for base in serve_dashboard(root):
        browser = Browser()
        try:
            seconds = browser.seconds_until(
                f"{base}/?page=Learning+curves&sweep=smoke",
                "latest iteration recorded: 3",
                deadline_s=150,
                then=(lambda: log([4, 5]), "latest iteration recorded: 5"),
            )
        finally:
            browser.close()
        assert seconds == seconds, "the page never showed the new iterations by itself"


def test_a_sweep_run_with_other_seeds_shows_its_seeds_in_the_legend(three_seed_store):
    from devtools import Browser

    for base in serve_dashboard(three_seed_store):
        browser = Browser()
        try:
            url = f"{base}/?page=Learning+curves&sweep=smoke"
            assert browser.seconds_until(url, "(n=3)", deadline_s=150) > 0  # not nan
        finally:
            browser.close()


def test_a_replay_link_plays_a_shipped_policy_in_a_real_browser(tmp_path):
    """`?policy=FILE&seed=N` opens Replay on that policy and episode, on any store (here an
    empty one), with the episode's animation, its return and the next episode."""
    from devtools import Browser

    for url in serve_dashboard(tmp_path):
        browser = Browser()
        try:
            page = f"{url}/replay?policy=link-2dsp-r024.pt&seed=3"
            seconds, dom = browser.wait_for(page, "next episode", deadline_s=240)
        finally:
            browser.close()
        assert seconds == seconds, "the episode never showed"
        assert "link-2dsp-r024.pt" in dom and "return of this episode" in dom
        assert "/media/" in dom  # the GIF, served by Streamlit's media endpoint
        assert "Deploy" not in dom


PANEL_BOXES = """Array.from(document.querySelectorAll('.js-plotly-plot')).map(plot => {
  const box = e => { if (!e) return null; const r = e.getBoundingClientRect();
                     return {left: r.left, top: r.top, right: r.right, bottom: r.bottom}; };
  return {title: box(plot.querySelector('.gtitle')), toolbar: box(plot.querySelector('.modebar')),
          area: box(plot.querySelector('.draglayer .nsewdrag'))};
})"""
"""Each chart's title, toolbar and plot area as the page lays them out (px, from the top left)."""


def overlap(a: dict, b: dict) -> bool:
    return (
        a["left"] < b["right"]
        and b["left"] < a["right"]
        and a["top"] < b["bottom"]
        and (b["top"] < a["bottom"])
    )


def test_the_paper_panels_line_up_and_no_toolbar_covers_a_title(
    filled_store, monkeypatch, tmp_path
):
    """The paper's three panels side by side in Chromium (their titles of one and two lines):
    plot areas of one height at one height, titles at one height above them, each toolbar clear
    of its title."""
    from devtools import Browser

    experiments = tmp_path / "experiments"
    experiments.mkdir()
    panel = 'budget = "smoke"\nseeds = 2\n[grid]\ntask = ["edge"]\nhistory = [2]\nprotocol = '
    for part, protocols in (("edge-history", '["2d"]'), ("edge-obs", '["2d", "sensor"]'),
                            ("link-obs", '["sensor"]')):  # fmt: skip
        (experiments / f"{part}.toml").write_text(panel + protocols + "\n")
    (experiments / "paper.toml").write_text('include = ["edge-history", "edge-obs", "link-obs"]\n')
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(experiments))
    for base in serve_dashboard(filled_store):
        browser = Browser()
        try:
            url = f"{base}/?page=Learning+curves&sweep=paper"
            panels = browser.evaluate_when(url, "scatterlayer", PANEL_BOXES, deadline_s=150)
        finally:
            browser.close()
    assert panels is not None and len(panels) == 3, panels
    for box, key in (("area", "top"), ("area", "bottom"), ("title", "top")):
        edges = [p[box][key] for p in panels]
        assert max(edges) - min(edges) <= 1, (box, key, edges)
    for p in panels:
        assert not overlap(p["title"], p["toolbar"]), p
        assert p["title"]["bottom"] <= p["area"]["top"], p  # the title above the plot


SWEEP_ROWS = """(() => {
  const table = document.querySelector('[data-testid="stMarkdownContainer"] table');
  if (!table) return null;
  const rows = [...table.querySelectorAll('tbody tr')];
  const bottom = table.parentElement.getBoundingClientRect().bottom;
  const cut = rows.filter(r => r.getBoundingClientRect().bottom > bottom + 1);
  return {labels: rows.map(r => r.cells[0].innerText), clipped: cut.length,
          scroll: [table.parentElement.scrollHeight, table.parentElement.clientHeight]};
})()"""


def test_the_sweeps_table_holds_every_sweep_in_full_rows(filled_store):
    """The dashboard's first page in Chromium: one row per recorded sweep and experiment file,
    each in the page as text, none cut or scrolled inside the table."""
    from devtools import Browser

    experiment_files = sorted(path.stem for path in (ROOT / "experiments").glob("*.toml"))
    for base in serve_dashboard(filled_store):
        browser = Browser()
        try:
            table = browser.evaluate_when(f"{base}/", "smoke · smoke · 2 seeds", SWEEP_ROWS)
        finally:
            browser.close()
    assert table is not None
    assert "smoke · smoke · 2 seeds" in table["labels"]
    assert len(table["labels"]) == len(experiment_files)  # smoke recorded, the rest not run
    assert table["clipped"] == 0
    scroll_height, client_height = table["scroll"]
    assert scroll_height <= client_height + 1  # nothing to scroll to inside the table
