"""Runs and metric histories of a sweep from MLflow, into pandas.

One search for the sweep's runs and one query for all their metric points (a single SQL query
on a local sqlite store; one history request per run and metric on a tracking server).
"""

from dataclasses import dataclass

import pandas as pd
import sqlalchemy
from mlflow.entities import Run
from mlflow.tracking import MlflowClient

from swarmcomm.runs.cell_states import SWEEP_EXPERIMENT
from swarmcomm.runs.invocations import Invocation, recorded_invocations
from swarmcomm.runs.registry import Sweep
from swarmcomm.runs.tracking import search_all
from swarmcomm.tasks import all_metrics

RUN_COLUMNS = [
    "part",
    "variant",
    "seed",
    "key",
    "run_id",
    "status",
    "iteration",
    "return_mean",
    "git_commit",
]
TRAINING_CURVES = ("return_mean", "return_std", "env_steps")  # logged for every task


def curve_metrics() -> tuple[str, ...]:
    """What the curves read: the training curves and every registered task's metrics."""
    return (*TRAINING_CURVES, *all_metrics())


def size_return_metrics(sweep: Sweep) -> tuple[str, ...]:
    """``return_mean_nN`` for every swarm size ``N`` that a cell of the sweep trains on beside
    others (a run on several sizes logs its return per size), smallest first; () for a sweep
    of single sizes."""
    sizes = {n for cell in sweep.cells if len(cell.config.sizes) > 1 for n in cell.config.sizes}
    return tuple(f"return_mean_n{n}" for n in sorted(sizes))


def sweep_runs(
    client: MlflowClient, sweep: Sweep, experiment: str = SWEEP_EXPERIMENT
) -> pd.DataFrame:
    """One row per cell of the sweep (shared cells appear in each part they belong to).

    Columns: part (the sweep file the cell comes from), variant, seed, key, run_id (None while
    pending), status (FINISHED, RUNNING, FAILED, KILLED or PENDING), iteration, return_mean,
    git_commit (of the code that trained it). Of several finished runs of one key (trained
    twice, in two stores later merged) the earliest is the cell's.
    """
    return runs_of(sweep, cell_runs_by_key(client, experiment))


@dataclass(frozen=True)
class CellRun:
    """What a sweep's table shows of a cell's run."""

    run_id: str
    status: str
    start_time: int  # ms since the epoch
    iteration: int
    return_mean: float | None
    git_commit: str | None


def cell_runs_by_key(
    client: MlflowClient, experiment: str = SWEEP_EXPERIMENT
) -> dict[str, CellRun]:
    """Run key -> the run that stands for that cell: its earliest finished run, else its latest
    run. One read of the store, shared by the tables of several sweeps (`runs_of`).

    A local (sqlite) store is read by one query of the few columns the tables show (MLflow's
    search loads every param and tag of every run: seconds for the reference's 170 runs);
    any other store by MLflow's search. Both give the same runs (`tests/analysis`)."""
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return {}
    uri = client.tracking_uri
    if uri.startswith("sqlite:"):
        runs = _sqlite_cell_runs(uri, exp.experiment_id)
    else:
        runs = [_cell_run(r) for r in search_all(client, [exp.experiment_id], "tags.kind = 'cell'")]
    by_key: dict[str, CellRun] = {}
    for key, run in sorted(runs, key=lambda pair: pair[1].start_time):
        if key and (key not in by_key or by_key[key].status != "FINISHED"):
            by_key[key] = run
    return by_key


def _cell_run(run: Run) -> tuple[str | None, CellRun]:
    tags = run.data.tags
    summary = CellRun(
        run.info.run_id,
        run.info.status,
        run.info.start_time,
        int(tags.get("iteration", 0)),
        run.data.metrics.get("return_mean"),
        tags.get("git_commit"),
    )
    return tags.get("run_key"), summary


CELL_RUNS_SQL = """
SELECT runs.run_uuid, runs.status, runs.start_time, tags.key, tags.value, latest.value
FROM runs
JOIN tags AS kind ON kind.run_uuid = runs.run_uuid AND kind.key = 'kind' AND kind.value = 'cell'
LEFT JOIN tags ON tags.run_uuid = runs.run_uuid
    AND tags.key IN ('run_key', 'iteration', 'git_commit')
LEFT JOIN latest_metrics AS latest ON latest.run_uuid = runs.run_uuid
    AND latest.key = 'return_mean'
WHERE runs.experiment_id = :experiment AND runs.lifecycle_stage = 'active'
"""


def _sqlite_cell_runs(uri: str, experiment_id: str) -> list[tuple[str | None, CellRun]]:
    engine = sqlalchemy.create_engine(uri.split("?")[0])
    try:
        with engine.connect() as connection:
            rows = connection.execute(
                sqlalchemy.text(CELL_RUNS_SQL), {"experiment": int(experiment_id)}
            ).all()
    finally:
        engine.dispose()
    fields: dict[str, dict] = {}
    for run_id, status, start, key, value, latest in rows:
        run = fields.setdefault(run_id, {"status": status, "start": start, "return": latest})
        if key is not None:
            run[key] = value
    return [
        (
            run.get("run_key"),
            CellRun(
                run_id,
                run["status"],
                run["start"],
                int(run.get("iteration", 0)),
                run["return"],
                run.get("git_commit"),
            ),
        )
        for run_id, run in fields.items()
    ]


def runs_of(sweep: Sweep, by_key: dict[str, CellRun]) -> pd.DataFrame:
    """`sweep_runs`'s table, from the store's cell runs read once (`cell_runs_by_key`)."""
    rows = []
    for cell in sweep.cells:
        run = by_key.get(cell.key)
        rows.append(
            {
                "part": cell.sweep,
                "variant": cell.variant,
                "seed": cell.seed,
                "key": cell.key,
                "run_id": run.run_id if run else None,
                "status": run.status if run else "PENDING",
                "iteration": run.iteration if run else 0,
                "return_mean": run.return_mean if run else None,
                "git_commit": run.git_commit if run else None,
            }
        )
    return pd.DataFrame(rows, columns=RUN_COLUMNS)


def recorded_sweeps(client: MlflowClient, experiment: str = SWEEP_EXPERIMENT) -> list[Invocation]:
    """Every sweep invocation recorded in the store (the sweep as it was run), oldest first."""
    return recorded_invocations(client, experiment)


def has_runs(client: MlflowClient, experiment: str = SWEEP_EXPERIMENT) -> bool:
    """Does the store hold any sweep cell's run?"""
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return False
    return bool(client.search_runs([exp.experiment_id], "tags.kind = 'cell'", max_results=1))


def metric_histories(
    client: MlflowClient, run_ids: list[str], metrics: tuple[str, ...] | None = None
) -> pd.DataFrame:
    """Long table of metric points: run_id, metric, step, value (latest value per step).

    ``metrics`` defaults to `curve_metrics`.
    """
    metrics = curve_metrics() if metrics is None else metrics
    run_ids = [r for r in run_ids if r]
    if not run_ids:
        return pd.DataFrame(columns=["run_id", "metric", "step", "value"])
    uri = client.tracking_uri
    if uri.startswith("sqlite:"):
        frame = _sqlite_histories(uri, run_ids, metrics)
    else:
        frame = pd.DataFrame(
            [
                {
                    "run_id": run_id,
                    "metric": m.key,
                    "step": m.step,
                    "value": m.value,
                    "timestamp": m.timestamp,
                }
                for run_id in run_ids
                for key in metrics
                for m in client.get_metric_history(run_id, key)
            ],
            columns=["run_id", "metric", "step", "value", "timestamp"],
        )
    frame = frame.sort_values("timestamp").drop_duplicates(
        ["run_id", "metric", "step"], keep="last"
    )
    return (
        frame.drop(columns="timestamp")
        .sort_values(["run_id", "metric", "step"])
        .reset_index(drop=True)
    )


def _sqlite_histories(uri: str, run_ids: list[str], metrics: tuple[str, ...]) -> pd.DataFrame:
    engine = sqlalchemy.create_engine(uri.split("?")[0])
    query = sqlalchemy.text(
        "SELECT run_uuid AS run_id, key AS metric, step, value, timestamp FROM metrics "
        "WHERE run_uuid IN :runs AND key IN :keys"
    ).bindparams(
        sqlalchemy.bindparam("runs", expanding=True), sqlalchemy.bindparam("keys", expanding=True)
    )
    try:
        with engine.connect() as connection:
            return pd.read_sql(query, connection, params={"runs": run_ids, "keys": list(metrics)})
    finally:
        engine.dispose()


class HistoryCache:
    """Metric histories for pages that refresh: a finished run's history is read once, only
    unfinished runs are read again on each call."""

    def __init__(self, client: MlflowClient, metrics: tuple[str, ...] | None = None) -> None:
        self.client = client
        self.metrics = curve_metrics() if metrics is None else metrics
        self._finished: dict[tuple[str, tuple[str, ...]], pd.DataFrame] = {}

    def histories(self, runs: pd.DataFrame, metrics: tuple[str, ...] | None = None) -> pd.DataFrame:
        """`metric_histories` of the runs in ``runs`` (a `sweep_runs` frame), of ``metrics``
        (the cache's own by default)."""
        metrics = self.metrics if metrics is None else metrics
        ids = list(dict.fromkeys(runs["run_id"].dropna()))
        finished = set(runs.loc[runs["status"] == "FINISHED", "run_id"])
        missing = [i for i in ids if i in finished and (i, metrics) not in self._finished]
        if missing:
            frame = metric_histories(self.client, missing, metrics)
            groups = dict(iter(frame.groupby("run_id")))
            for run_id in missing:
                self._finished[run_id, metrics] = groups.get(run_id, frame.iloc[:0])
        parts = [self._finished[i, metrics] for i in ids if (i, metrics) in self._finished]
        live = [i for i in ids if i not in finished]
        if live:
            parts.append(metric_histories(self.client, live, metrics))
        if not parts:
            return metric_histories(self.client, [], metrics)
        return pd.concat(parts, ignore_index=True)
