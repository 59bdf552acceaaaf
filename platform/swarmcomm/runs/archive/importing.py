"""Importing an archive: its runs and sweep invocations recreated in any MLflow store."""

import json
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import sqlalchemy
from mlflow.entities import Metric, Param
from mlflow.store.tracking.dbmodels.models import SqlLatestMetric, SqlMetric
from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore
from mlflow.tracking import MlflowClient

from swarmcomm.runs.archive.files import (
    SOURCE_RUN_ID,
    ArchiveError,
    InvocationRecord,
    RunRecord,
    archive_files,
    checkpoint_iteration,
    read_invocation_file,
    read_run_file,
)
from swarmcomm.runs.archive.writing import (
    added_text,
    artifact_paths,
    later_points,
    metric_history,
)
from swarmcomm.runs.cell_states import IMPORTED_FROM_TAG, REASON_TAG, cell_run_name
from swarmcomm.runs.invocations import RECORD, settle_invocation
from swarmcomm.runs.tracking import (
    CHECKPOINT_DIR,
    EVALUATION_PREFIX,
    experiment_id,
    search_all,
)

METRICS_PER_BATCH, PARAMS_PER_BATCH = 1000, 100


@dataclass
class ImportReport:
    runs: list[str] = field(default_factory=list)  # run keys created
    resumable: list[str] = field(default_factory=list)  # unfinished cells created (KILLED)
    present: list[str] = field(default_factory=list)  # run keys the store held already
    extended: list[str] = field(default_factory=list)  # of those, runs given later records
    # of those, cells the store finished in another training than the archive's (its own kept)
    other_trainings: list[str] = field(default_factory=list)
    invocations: list[str] = field(default_factory=list)  # invocations created


def import_archive(
    client: MlflowClient, source: Path, log: Callable[[str], None] = lambda line: None
) -> ImportReport:
    """Recreate the archive's runs and invocations in the store behind ``client``.

    Every file is read and checked first; a bad file or a run key the store holds with other
    params raises `ArchiveError` before anything is written. An unfinished snapshot is imported
    only for a cell the store has not finished nor taken as far.
    """
    files = archive_files(Path(source))
    runs = [(path, read_run_file(path)) for path in files.runs]
    snapshots = [(path, read_run_file(path, finished=False)) for path in files.unfinished]
    invocations = [read_invocation_file(path) for path in files.sweeps]
    report = ImportReport()
    existing = _runs_by_key(client, {record.experiment for _, record in runs + snapshots})
    archived = {(record.experiment, record.key) for _, record in runs}
    todo, resumable, extend, others = [], [], [], []
    for path, record in runs + snapshots:
        found = existing.get((record.experiment, record.key), [])
        for run in found:  # (a run that failed before training has no params to compare)
            if run.data.params and dict(run.data.params) != record.params:
                difference = _first_difference(record.params, dict(run.data.params))
                raise ArchiveError(
                    f"{path}: run key {record.key} is in the store already (run "
                    f"{run.info.run_id}) with other params ({difference})"
                )
        if record.status == "FINISHED":
            finished = [run for run in found if run.info.status == "FINISHED"]
            (report.present if finished else report.runs).append(record.key)
            if not finished:
                todo.append(record)
            same = [run for run in finished if _same_training(run, record)]
            extend += [(run, record) for run in same]
            if finished and not same:
                report.other_trainings.append(record.key)
                others.append((finished[0], record))
        elif (record.experiment, record.key) not in archived and not _taken_as_far(found, record):
            resumable.append(record)
    parents = _ensure_invocations(client, invocations, report, log)
    label = str(source)
    for record in todo:
        _create_run(client, record, parents.get(record.parent_invocation), label)
        log(f"  + {record.key}  {record.run_name}")
    for run, record in extend:
        if added := _add_later_records(client, run, record):
            report.extended.append(record.key)
            log(f"  ^ {record.key}  {record.run_name} ({added})")
    for run, record in others:
        log(
            f"  = {record.key}  {record.run_name}: kept the store's run {run.info.run_id}, "
            "another training of this cell than the archive's"
        )
    for record in resumable:
        parent = parents.get(record.parent_invocation)
        iteration = checkpoint_iteration(record)
        why = (
            f"unfinished where it trained (checkpoint at iteration {iteration}); imported "
            "from an archive: the next sweep resumes it"
        )
        tags = {"attempts": "0", REASON_TAG: why}
        _create_run(client, record, parent, label, status="KILLED", tags=tags)
        report.resumable.append(record.key)
        log(
            f"  ~ {record.key}  {record.run_name} (to resume from iteration "
            f"{checkpoint_iteration(record)})"
        )
    for invocation in invocations:  # an archived sweep whose cells are all here has finished
        if parent := parents.get(invocation.invocation):
            keys = [cell["key"] for cell in invocation.record["cells"]]
            created = invocation.invocation in report.invocations  # else the store's own
            otherwise = "KILLED" if created else None  # stopped at its cells' last activity
            settle_invocation(client, invocation.experiment, parent, keys, otherwise)
    return report


def _same_training(run, record: RunRecord) -> bool:
    """Is the store's run the training the record holds (imported from it, or trained here)?"""
    return run.data.tags.get(SOURCE_RUN_ID, run.info.run_id) == record.source_run_id


def _add_later_records(client: MlflowClient, run, record: RunRecord) -> str:
    """Log to the store's ``run`` the metrics and artifacts of ``record`` it lacks: what was
    recorded on the run after an earlier import of its file (an evaluation, say, or the later
    points of an evaluation made again). Returns what was added, "" when nothing was."""
    run_id = run.info.run_id
    metrics = {name: h for name, h in record.metrics.items() if name not in run.data.metrics}
    again = {}
    for name, history in record.metrics.items():
        if name in run.data.metrics and name.startswith(EVALUATION_PREFIX):
            later = later_points(metric_history(client, run_id, name), history)
            if later["step"]:
                again[name] = later
    present = set(artifact_paths(client, run_id))
    artifacts = {
        path: content
        for path, content in record.artifacts.items()
        if path not in present and not path.startswith(f"{CHECKPOINT_DIR}/")
    }
    if not metrics and not again and not artifacts:
        return ""
    _log_metrics(client, run_id, metrics)
    # keys the run holds already: MLflow's own batches keep their latest values
    log_metrics_by_batches(client, run_id, metric_points(again))
    _log_artifacts(client, run_id, artifacts)
    return added_text(len(metrics) + len(again), len(artifacts))


def _taken_as_far(runs: list, record: RunRecord) -> bool:
    """Has the store finished this cell, or trained a run of it at least as far?"""
    return any(
        run.info.status == "FINISHED"
        or int(run.data.tags.get("iteration", "0")) >= checkpoint_iteration(record)
        for run in runs
    )


def _runs_by_key(client: MlflowClient, experiments: set[str]) -> dict[tuple[str, str], list]:
    """(experiment, run key) -> every run of that key, for the given experiments."""
    found: dict[tuple[str, str], list] = {}
    for name in experiments:
        exp = client.get_experiment_by_name(name)
        if exp is None:
            continue
        for run in search_all(client, [exp.experiment_id]):
            if key := run.data.tags.get("run_key"):
                found.setdefault((name, key), []).append(run)
    return found


def _first_difference(ours: dict[str, str], theirs: dict[str, str]) -> str:
    for name in sorted(set(ours) | set(theirs)):
        if ours.get(name) != theirs.get(name):
            return f"{name}: {ours.get(name, 'missing')} here, {theirs.get(name, 'missing')} there"
    return "none"


def _ensure_invocations(
    client: MlflowClient,
    invocations: list[InvocationRecord],
    report: ImportReport,
    log: Callable[[str], None],
) -> dict[str, str]:
    """Invocation id -> its parent run in the store (created when missing)."""
    parents: dict[str, str] = {}
    for name in sorted({inv.experiment for inv in invocations}):
        exp = client.get_experiment_by_name(name)
        if exp is None:
            continue
        for run in client.search_runs([exp.experiment_id], "tags.kind = 'sweep'", max_results=5000):
            if "invocation" in run.data.tags:
                parents.setdefault(run.data.tags["invocation"], run.info.run_id)
    for record in invocations:
        if record.invocation in parents:
            continue
        exp_id = experiment_id(client, record.experiment)
        run = client.create_run(exp_id, start_time=record.start_time, tags=record.tags)
        run_id = run.info.run_id
        try:
            client.log_text(run_id, json.dumps(record.record), RECORD)
            # An archived sweep is not running anywhere: it finished, or it stopped.
            status = "FINISHED" if record.status == "FINISHED" else "KILLED"
            client.set_terminated(run_id, status, end_time=record.end_time or record.start_time)
        except BaseException:
            client.delete_run(run_id)
            raise
        parents[record.invocation] = run_id
        report.invocations.append(record.invocation)
        log(f"  + sweep {record.name} ({record.invocation})")
    return parents


def _create_run(
    client: MlflowClient,
    record: RunRecord,
    parent: str | None,
    label: str,
    status: str = "FINISHED",
    tags: dict[str, str] | None = None,
) -> str:
    """A run holding everything in ``record``, ended with ``status``; nothing is left of it on
    failure. ``tags`` are set over the record's."""
    tags = {
        **record.tags,
        IMPORTED_FROM_TAG: label,
        SOURCE_RUN_ID: record.source_run_id,
        **(tags or {}),
    }
    if parent:
        tags["mlflow.parentRunId"] = parent
    name = imported_name(record)
    tags["mlflow.runName"] = name
    exp_id = experiment_id(client, record.experiment)
    run = client.create_run(exp_id, start_time=record.start_time, tags=tags, run_name=name)
    run_id = run.info.run_id
    try:
        params = [Param(k, v) for k, v in sorted(record.params.items())]
        for start in range(0, len(params), PARAMS_PER_BATCH):
            client.log_batch(run_id, params=params[start : start + PARAMS_PER_BATCH])
        _log_metrics(client, run_id, record.metrics)
        _log_artifacts(client, run_id, record.artifacts)
        client.set_terminated(run_id, status, end_time=record.end_time)
    except BaseException:
        client.delete_run(run_id)
        raise
    return run_id


def imported_name(record: RunRecord) -> str | None:
    """A cell run's name as this version names cells (`cell_run_name`), whatever name it was
    archived with; other runs keep theirs."""
    tags = record.tags
    if tags.get("kind") != "cell" or not {"sweep", "variant"} <= tags.keys():
        return record.run_name or None
    seed = record.params.get("seed", tags.get("seed", "?"))
    return cell_run_name(tags["sweep"], tags["variant"], seed, record.key)


def _log_metrics(client: MlflowClient, run_id: str, metrics: dict[str, dict[str, list]]) -> None:
    """Archived metric histories of keys the run holds no points of: in one insert on a local
    sqlite store, else by MLflow's batches (which a remote store's client retries through an
    outage)."""
    points = metric_points(metrics)
    store = client._tracking_client.store  # the store MLflow opened for this client
    if isinstance(store, SqlAlchemyStore) and store.db_type == "sqlite":
        insert_new_metrics(store, run_id, points)
    else:
        log_metrics_by_batches(client, run_id, points)


def metric_points(metrics: dict[str, dict[str, list]]) -> list[Metric]:
    """Archived metric histories (``{name: {"step", "value", "timestamp"}}``) as MLflow points."""
    return [
        Metric(name, float(value), int(timestamp), int(step))
        for name, history in metrics.items()
        for step, value, timestamp in zip(
            history["step"], history["value"], history["timestamp"], strict=True
        )
    ]


def log_metrics_by_batches(client: MlflowClient, run_id: str, points: list[Metric]) -> None:
    """``points`` through MLflow's `log_batch`, at most its limit of metrics a call."""
    for start in range(0, len(points), METRICS_PER_BATCH):
        client.log_batch(run_id, metrics=points[start : start + METRICS_PER_BATCH])


def insert_new_metrics(store: SqlAlchemyStore, run_id: str, points: list[Metric]) -> None:
    """The rows `log_metrics_by_batches` makes, in one transaction, for points of keys the run
    holds none of (a new run's, or the new keys of a later record).

    MLflow's `log_batch` builds an ORM object per point and compares each with the key's
    latest value: most of an import's time (about two thirds of a reference import's). Here
    MLflow's own table models take the rows at once, by its rules: a repeated point kept
    once, NaN stored as 0 with its flag, infinities as the largest floats, and a key's latest
    value the first point of the largest (step, timestamp, stored value). Tested against
    `log_metrics_by_batches`, row for row.
    """
    rows, latest = [], {}
    for point in dict.fromkeys(points):  # MLflow keeps a repeated point once
        is_nan, value = store.sanitize_metric_value(point.value)
        row = {
            "run_uuid": run_id,
            "key": point.key,
            "value": value,
            "timestamp": point.timestamp,
            "step": point.step,
            "is_nan": is_nan,
        }
        rows.append(row)
        best = latest.get(point.key)
        order = (point.step, point.timestamp, value)
        if best is None or order > (best["step"], best["timestamp"], best["value"]):
            latest[point.key] = row
    if not rows:
        return
    with store.ManagedSessionMaker() as session:  # committed as it closes
        session.execute(sqlalchemy.insert(SqlMetric), rows)
        session.execute(sqlalchemy.insert(SqlLatestMetric), list(latest.values()))


def _log_artifacts(client: MlflowClient, run_id: str, artifacts: dict[str, bytes]) -> None:
    if not artifacts:
        return
    with tempfile.TemporaryDirectory() as tmp:
        for name, content in artifacts.items():
            path = Path(tmp) / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content)
        client.log_artifacts(run_id, tmp)
