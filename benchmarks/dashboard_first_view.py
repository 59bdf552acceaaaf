"""How long a fresh dashboard server takes to show its first pages in a real browser.

Fills a fresh store with a recorded paper-sized sweep (88 cell runs x 200 iterations of the
plotted metrics), starts ``platform dashboard`` on it, waits for its health check, then loads
the Sweeps page and the sweep's Learning curves page in headless Chromium (a new browser each,
driven over its DevTools protocol, the DOM polled every 0.1 s), and prints the seconds from
opening the page (Sweeps: the address the server opens, ``/``) until its table or chart is in
the DOM: the first view (the server's first
script run, imports included, right after its health check) and a second visit.

    python benchmarks/dashboard_first_view.py [--runs 88] [--iterations 200]

With ``--store DIR`` it serves an existing results folder instead (say, one filled by
``platform import results/reference``: the 169 runs behind the report) and times the Sweeps
page and the paper grid's Learning curves there:

    SWARMCOMM_RESULTS=/tmp/reference platform import results/reference
    python benchmarks/dashboard_first_view.py --store /tmp/reference

``--watch`` serves it as ``platform dashboard --watch`` does (Streamlit watching the sources);
``--later 20`` adds a third visit 20 s after the second, as a user comes back to a page (the
store's reads are cached for 10 s); ``--rounds 5`` starts five servers one after another and
adds each visit's median and range over them (a fresh browser's timings vary by a second).
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
from mlflow.entities import Metric

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from devtools import CHROMIUM, Browser, free_port  # noqa: E402  (the tests' DevTools helper)

METRICS = ("return_mean", "env_steps", "edges", "too_close", "linked", "link_quality")
# The paper grid's 11 distinct variants (x 8 seeds = its 88 unique runs).
PAPER_VARIANTS = [
    *[("edge", "2d", h) for h in (2, 4, 8)],
    *[("edge", p, 2) for p in ("1d", "d", "b", "sensor")],
    *[("link", p, 2) for p in ("sensor", "1d", "2d", "2dsp")],
]


def fill(root: Path, runs: int, iterations: int) -> None:
    """A recorded sweep ``bench`` of ``runs`` finished cells (synthetic metrics)."""
    from swarmcomm.runs.cell_states import SWEEP_EXPERIMENT
    from swarmcomm.runs.invocations import record_invocation
    from swarmcomm.runs.registry import load_sweep
    from swarmcomm.runs.tracking import experiment_id, open_store

    seeds = max(1, runs // len(PAPER_VARIANTS))
    arms = "".join(
        f'[arms.{task}-{protocol}-h{history}]\ntask = "{task}"\nprotocol = "{protocol}"\n'
        f"history = {history}\n"
        for task, protocol, history in PAPER_VARIANTS
    )
    (root / "experiments").mkdir(parents=True)
    (root / "experiments" / "bench.toml").write_text(f'budget = "paper"\nseeds = {seeds}\n{arms}')
    os.environ["SWARMCOMM_EXPERIMENTS"] = str(root / "experiments")
    client = open_store()
    exp = experiment_id(client, SWEEP_EXPERIMENT)
    sweep = load_sweep("bench")
    parent = record_invocation(client, SWEEP_EXPERIMENT, sweep)
    rng = np.random.default_rng(0)
    seen = set()
    for cell in sweep.cells:
        seen.add(cell.key)
        tags = {"kind": "cell", "run_key": cell.key, "mlflow.parentRunId": parent}
        run = client.create_run(exp, tags=tags)
        now = int(time.time() * 1000)
        points = [
            Metric(name, float(rng.normal()), now, step)
            for step in range(1, iterations + 1)
            for name in METRICS
        ]
        for start in range(0, len(points), 1000):
            client.log_batch(run.info.run_id, metrics=points[start : start + 1000])
        client.set_terminated(run.info.run_id, "FINISHED")
    client.set_terminated(parent, "FINISHED")
    print(f"store: {len(seen)} runs x {iterations} iterations x {len(METRICS)} metrics")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=88)
    parser.add_argument("--iterations", type=int, default=200)
    parser.add_argument("--store", type=Path, help="an existing results folder to serve")
    parser.add_argument(
        "--watch", action="store_true", help="serve with `platform dashboard --watch`"
    )
    parser.add_argument(
        "--later",
        type=float,
        default=0.0,
        help="also visit both pages again after this many seconds (the pages' caches older)",
    )
    parser.add_argument(
        "--rounds", type=int, default=1, help="start this many servers, one after another"
    )
    args = parser.parse_args()
    if CHROMIUM is None:
        sys.exit("needs chromium (apt-get install -y chromium)")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
        if args.store:
            os.environ["SWARMCOMM_RESULTS"] = str(args.store)
            sweep, table_marker = "paper&budget=paper&seeds=8", "paper · paper · 8 seeds"
        else:
            os.environ["SWARMCOMM_RESULTS"] = str(root / "results")
            fill(root, args.runs, args.iterations)
            sweep, table_marker = "bench", "bench · paper"
        times: dict[tuple[str, str], list[float]] = {}
        for _ in range(args.rounds):
            for key, seconds in one_server(args, sweep, table_marker).items():
                times.setdefault(key, []).append(seconds)
        if args.rounds > 1:
            print(f"over {args.rounds} servers: median [min, max]")
            for (visit, name), values in times.items():
                low, mid, high = np.min(values), np.median(values), np.max(values)
                print(f"{visit:12s} {name:16s} {mid:6.1f} s [{low:.1f}, {high:.1f}]")


def one_server(args: argparse.Namespace, sweep: str, table_marker: str) -> dict:
    """Start a dashboard server on the store, time its pages' visits in new browsers, stop
    it: (visit, page) -> seconds, each also printed."""
    times = {}
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "dashboard", "--port", str(port)]
        + ["--watch"] * args.watch,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        started = time.perf_counter()
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health") as r:
                    if r.read() == b"ok":
                        break
            except OSError:
                time.sleep(0.2)
        print(f"server healthy after {time.perf_counter() - started:.1f} s")
        base = f"http://127.0.0.1:{port}"
        pages = [
            ("Sweeps", f"{base}/", table_marker),  # the page `platform dashboard` opens
            ("Learning curves", f"{base}/?page=Learning+curves&sweep={sweep}", "plotly"),
        ]
        visits = [("first view", 0.0), ("second visit", 0.0)]
        if args.later:
            visits.append((f"{args.later:.0f} s later", args.later))
        for visit, wait in visits:
            time.sleep(wait)
            for name, url, marker in pages:
                chrome = Browser()  # a new browser: a new Streamlit session
                try:
                    seconds = chrome.seconds_until(url, marker)
                finally:
                    chrome.close()
                times[visit, name] = seconds
                print(f"{visit:12s} {name:16s} {seconds:6.1f} s")
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)
    return times


if __name__ == "__main__":
    main()
