"""What every page of the dashboard shares: the store, the sweep and run pickers, live refresh.

The pages read the store only through `swarmcomm.analysis` and these helpers (which open it
with `swarmcomm.runs.tracking.open_store` and read the experiment files' registry).
"""

import argparse
import os

import pandas as pd
import streamlit as st

from swarmcomm.analysis import (
    HistoryCache,
    curve_metrics,
    has_runs,
    recorded_sweeps,
    size_return_metrics,
    sweep_runs,
)
from swarmcomm.runs.archive import ArchiveError, archive_files
from swarmcomm.runs.paths import reference_dir
from swarmcomm.runs.registry import (
    ExperimentError,
    Sweep,
    experiments_dir,
    list_sweeps,
    load_sweep,
)
from swarmcomm.runs.tracking import default_tracking_uri, open_store
from swarmcomm.tasks import Metric, get_task

NOT_RUN = " (not launched by name)"  # its cells may still be finished, by another sweep
LIVE_EVERY_S = 5.0  # refresh period of a page while its sweep has running cells


def tracking_uri() -> str:
    """``--tracking-uri`` after ``--``, else ``$SWARMCOMM_TRACKING_URI``, else results/."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--tracking-uri", default=os.environ.get("SWARMCOMM_TRACKING_URI"))
    args, _ = parser.parse_known_args()
    return args.tracking_uri or default_tracking_uri()


@st.cache_resource
def client(uri: str):
    return open_store(uri)


def experiments_signature() -> tuple:
    """The experiment folder and each file's name, size and modification time: what
    `experiment_files` is cached under, so the files are read again only when one changes."""
    folder = experiments_dir().resolve()
    files = sorted(folder.glob("*.toml"))
    return (str(folder), *((f.name, f.stat().st_size, f.stat().st_mtime_ns) for f in files))


@st.cache_data(max_entries=4, show_spinner=False)
def experiment_files(signature: tuple) -> tuple[dict[str, Sweep], dict[str, str]]:
    """Every experiment file, read once while none changes: name -> its sweep at its own
    settings, and name -> why it does not load. ``signature`` (`experiments_signature`) keys
    the cache only."""
    sweeps, errors = {}, {}
    for name in list_sweeps():
        try:
            sweeps[name] = load_sweep(name)
        except ExperimentError as error:
            errors[name] = str(error)
    return sweeps, errors


@st.cache_data(ttl=10, show_spinner=False)
def sweep_choices(uri: str, experiments: tuple) -> dict[str, Sweep]:
    """Label -> sweep: every invocation recorded in the store (latest first), then the
    experiment files never run, at their own settings (a file that does not load is shown
    with its error on the Sweeps page). ``experiments`` (`experiments_signature`) keys the
    cache."""
    recorded = recorded_sweeps(client(uri))
    choices = {inv.sweep.label: inv.sweep for inv in reversed(recorded)}
    ran = {sweep.name for sweep in choices.values()}
    for name, sweep in experiment_files(experiments)[0].items():
        if name not in ran:
            choices[f"{sweep.label}{NOT_RUN}"] = sweep
    return choices


def choices(uri: str) -> dict[str, Sweep]:
    return sweep_choices(uri, experiments_signature())


def experiment_errors() -> dict[str, str]:
    """Experiment file name -> why it does not load."""
    return experiment_files(experiments_signature())[1]


@st.cache_resource
def history_cache(uri: str) -> HistoryCache:
    return HistoryCache(client(uri))


def sweep_metrics(sweep: Sweep) -> list[Metric]:
    """The per-step metrics the sweep's tasks declare, each once, in the tasks' order."""
    tasks = dict.fromkeys(cell.config.task for cell in sweep.cells)
    found = {m.name: m for task in tasks for m in get_task(task).metrics}
    return list(found.values())


def metric_label(metric: Metric | str | None) -> str:
    """A metric picker's line: a task's metric with its meaning and direction, the return, or
    the return of one swarm size (``return_mean_nN``)."""
    if metric is None:
        return "return_mean: mean episode return"
    if isinstance(metric, str):
        return f"{metric}: mean episode return of the arenas of {metric.rsplit('_n', 1)[1]} robots"
    arrow = "↑" if metric.higher_is_better else "↓"
    return f"{metric.name}: {metric.description} ({arrow})"


def reference_runs() -> int:
    """How many runs the reference archive beside this checkout holds (0: none there)."""
    try:
        return len(archive_files(reference_dir()).runs)
    except ArchiveError:
        return 0


def load(uri: str, sweep: Sweep) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The sweep's runs and their curve metrics; finished runs' histories are read only once."""
    runs = sweep_runs(client(uri), sweep)
    metrics = (*curve_metrics(), *size_return_metrics(sweep))
    return runs, history_cache(uri).histories(runs, metrics)


def live_every(running: bool, key: str) -> float | None:
    """While cells run, a toggle (on by default) refreshes the page every few seconds."""
    if not running:
        return None
    live = st.toggle(f"live: refresh every {LIVE_EVERY_S:.0f} s while cells run", True, key=key)
    return LIVE_EVERY_S if live else None


def wanted_label(options: dict[str, Sweep]) -> str | None:
    """The option a link asks for: ``?sweep=paper&budget=quick&seeds=8`` (budget and seeds
    optional); without one, the latest ``paper`` sweep run, else the latest sweep run, else
    (nothing run yet) the paper's grid."""
    params = st.query_params
    if "sweep" not in params:
        recorded = [label for label in options if not label.endswith(NOT_RUN)]
        papers = [label for label in recorded if options[label].name == "paper"]
        unrun_paper = [label for label in options if options[label].name == "paper"]
        return next(iter(papers + recorded + unrun_paper), None)
    name = params["sweep"]
    matches = [
        label
        for label, sweep in options.items()
        if sweep.name == name
        and params.get("budget") in (None, sweep.budget)
        and params.get("seeds") in (None, str(sweep.seeds))
    ]
    return matches[0] if matches else None


def pick_sweep(uri: str, key: str) -> Sweep | None:
    options = choices(uri)
    if not options:
        st.info("No sweep recorded in the store and no experiment files in experiments/.")
        return None
    labels = list(options)
    wanted = wanted_label(options)
    index = labels.index(wanted) if wanted else 0
    return options[st.selectbox("Sweep", labels, index=index, key=key)]


def chosen_sweep(uri: str, key: str) -> tuple[Sweep, pd.DataFrame, pd.DataFrame] | None:
    """The sweep picked on this page with its runs and histories, or None (and a message)."""
    sweep = pick_sweep(uri, key)
    if sweep is None:
        return None
    runs, histories = load(uri, sweep)
    if runs["run_id"].isna().all():
        no_runs_message(uri, sweep.name)
        return None
    return sweep, runs, histories


def no_runs_message(uri: str, sweep_name: str) -> None:
    """What to do next: on an empty store beside the reference archive, import it (the box
    above); otherwise, train the sweep."""
    if not has_runs(client(uri)) and reference_runs():
        st.info("Nothing to show yet: import the reference results (above) to see this page.")
        return
    st.info(
        f"No runs recorded for sweep **{sweep_name}** yet. Start it with "
        f"`platform sweep {sweep_name}` (or try `platform sweep smoke`)."
    )


def pick_run(uri: str, page: str, preferred: str | None = None, **selectbox) -> str | None:
    """A run of the sweep picked on this page (its id; ``preferred``, a run id, first when it
    is one of the sweep's), or None (and a message)."""
    chosen = chosen_sweep(uri, f"{page}_sweep")
    if chosen is None:
        return None
    runs = chosen[1].dropna(subset=["run_id"]).drop_duplicates("run_id")
    labels = {run_label(r): r.run_id for r in runs.itertuples()}
    ids = list(labels.values())
    index = ids.index(preferred) if preferred in ids else 0
    return labels[st.selectbox("Run", list(labels), index=index, **selectbox)]


def run_label(row) -> str:
    return f"{row.part}/{row.variant} seed {row.seed} ({row.status.lower()}) {row.run_id[:8]}"
