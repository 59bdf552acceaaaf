"""``platform ui`` and ``dashboard``: the MLflow browser and the Streamlit dashboard."""

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from swarmcomm.cli.options import add_tracking_uri
from swarmcomm.cli.serve import serve


def register(sub, tasks: Sequence[str], protocols: Sequence[str]) -> None:
    ui = sub.add_parser("ui", help="the MLflow UI on the results store")
    ui.add_argument("--port", type=int, default=5000, help="the port it listens on")
    ui.add_argument("--host", default="127.0.0.1", help="bind address (default: loopback only)")
    ui.add_argument(
        "--artifacts-destination",
        metavar="DIR_OR_URI",
        help="where the runs' artifacts go when clients send them through this server (a "
        "tracking server for several hosts; default: ./mlartifacts)",
    )
    ui.add_argument(
        "--allowed-hosts",
        metavar="NAMES",
        help="host names clients may reach this server by, comma-separated, e.g. "
        "'mlflow.lab,mlflow.lab:*' (default: loopback and private addresses only)",
    )
    add_tracking_uri(ui)
    ui.set_defaults(func=run_ui)

    dashboard = sub.add_parser("dashboard", help="the Streamlit results dashboard")
    dashboard.add_argument("--port", type=int, default=8501, help="the port it listens on")
    dashboard.add_argument("--host", default="127.0.0.1", help="bind address (default: loopback)")
    dashboard.add_argument(
        "--watch",
        action="store_true",
        help="rerun a page when its source or a module it imports changes (for editing the "
        "dashboard; each page's run then ends with a walk over every loaded module)",
    )
    add_tracking_uri(dashboard)
    dashboard.set_defaults(func=run_dashboard)


PLATFORM_EXPERIMENTS = ("sweeps", "swarmcomm", "tuning")


def run_ui(args: argparse.Namespace) -> int:
    from swarmcomm.runs.tracking import experiment_id, open_store

    client = open_store(args.tracking_uri)  # creates the local store when missing
    uri = client.tracking_uri
    ours = [e for e in client.search_experiments() if e.name in PLATFORM_EXPERIMENTS]
    for experiment in ours:  # stores written before experiments had a kind
        experiment_id(client, experiment.name)
    command = [
        sys.executable,
        "-m",
        "mlflow",
        "ui",
        "--backend-store-uri",
        uri,
        "--host",
        args.host,
        "--port",
        str(args.port),
        "--workers",
        "1",
    ]
    if args.artifacts_destination:
        command += ["--artifacts-destination", args.artifacts_destination]
    if args.allowed_hosts:
        command += ["--allowed-hosts", args.allowed_hosts]
    # A browser of runs needs no background job workers.
    env = {**os.environ, "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}
    print(f"MLflow UI on http://{args.host}:{args.port} (store {uri}); Ctrl-C stops it", flush=True)
    for experiment in ours:  # MLflow 3 opens its GenAI view unless the address asks for runs
        print(
            f"  {experiment.name}: http://{args.host}:{args.port}/#/experiments/"
            f"{experiment.experiment_id}?workflowType=machine_learning",
            flush=True,
        )
    return serve(command, env)


DASHBOARD_APP = Path(__file__).resolve().parents[3] / "dashboards" / "app.py"
# Streamlit runs the app's script when the first browser connects; the modules it imports are
# imported once per server. Importing them before the server starts, and doing there what
# the first view would do first (`warm_dashboard`), makes the first view fast.
DASHBOARD_PRELOAD = (
    "import sys; import swarmcomm.analysis, swarmcomm.analysis.figures, "
    "swarmcomm.runs.invocations, swarmcomm.runs.baselines, torch, plotly.graph_objects, "
    "mlflow.store.tracking.sqlalchemy_store, pandas.io.formats.style, streamlit; "
    "from swarmcomm.cli.servers import warm_dashboard; warm_dashboard(sys.argv[-1]); "
    "from streamlit.web.cli import main; sys.argv[0] = 'streamlit'; sys.exit(main())"
)


def warm_dashboard(uri: str) -> None:
    """In the dashboard's server process, before it serves: open the store ``uri`` (MLflow
    keeps its engine and schema check per process) and read the sweeps' records (kept per
    process by `swarmcomm.runs.invocations`), which every page's first view needs: about a
    second of the server's first view. A store that does not open is left to the page, which
    says why."""
    from swarmcomm.analysis import recorded_sweeps
    from swarmcomm.runs.tracking import open_store

    with contextlib.suppress(Exception):  # the page reports it, in its words, to the browser
        recorded_sweeps(open_store(uri))


def run_dashboard(args: argparse.Namespace) -> int:
    from swarmcomm.runs.tracking import open_store

    uri = args.tracking_uri or open_store().tracking_uri
    command = [
        sys.executable,
        "-c",
        DASHBOARD_PRELOAD,
        "run",
        str(DASHBOARD_APP),
        "--server.address",
        args.host,
        "--server.port",
        str(args.port),
        "--server.headless",
        "true",
        "--browser.gatherUsageStats",
        "false",
        # no "Deploy" button, from the first view on: this app is local (also set by the app)
        "--client.toolbarMode",
        "minimal",
        # Watching sources makes Streamlit walk every loaded module (torch's, MLflow's, ...)
        # after each script run, on the loop that serves the pages: seconds per view.
        "--server.fileWatcherType",
        "auto" if args.watch else "none",
        "--",
        "--tracking-uri",
        uri,
    ]
    print(f"dashboard on http://{args.host}:{args.port} (store {uri}); Ctrl-C stops it", flush=True)
    return serve(command)
