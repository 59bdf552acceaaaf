"""Runs as portable records: finished runs written to files, and recreated in any MLflow store.

An archive is a folder::

    runs/RUN_KEY.zip                 one finished run per file, named by its run key
    sweeps/NAME-INVOCATION.json      the sweep invocations those runs were trained under
    unfinished/RUN_KEY.zip           optional: cells part-way through, with their last checkpoint

A run file is a zip archive (deflate) of

- ``run.json``: the format version, run key, experiment, run name, status, start and end time
  (ms since the epoch), the run id it had where it trained, the invocation of the sweep that
  trained it, its params and tags;
- ``metrics.json``: every metric's full history, ``{name: {"step": [...], "value": [...],
  "timestamp": [...]}}`` (values as JSON numbers, ``NaN`` as Python's json writes it);
- ``artifacts/``: the run's artifacts (config, curve, evaluation tables), but for its
  checkpoints, of which only the final policy is kept, as ``artifacts/checkpoints/last.pt``
  (config, iteration, env_steps and the policy's parameters: what evaluating, exporting and
  replaying a run read; the value network and optimizer state stay where the run trained).

An unfinished file is the same record of a cell that has not finished, holding its whole last
checkpoint (value network, optimizer and random states too) instead of the policy alone:
imported, it is a KILLED run that the next sweep resumes from that checkpoint, so a cell cut off
when a machine goes away continues on another. It is rewritten as the cell progresses and
removed once the cell's finished run is archived.

An archive grows by adding files; a file in ``runs/`` or ``sweeps/`` is never rewritten.
Importing creates each run as a FINISHED run with the same run key, params, tags (plus
``imported_from`` and ``source_run_id``), histories, times and artifacts, and each invocation as
a sweep run, unless the store holds it already: importing twice changes nothing. Every file is
read and checked against the store before anything is written, so a bad archive changes nothing.

Built on MLflow's public client API only (``log_batch``, ``log_artifacts``), so any store works:
the local sqlite default, a tracking server, PostgreSQL behind one.
"""

import io
import json
import os
import tempfile
import zipfile
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from mlflow.entities import Metric, Param
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from swarmcomm.runs.invocations import RECORD, recorded_invocations
from swarmcomm.runs.registry import Cell, load_sweep, sweep_name, unique_cells
from swarmcomm.runs.sweep import IMPORTED_FROM_TAG, REASON_TAG, SWEEP_EXPERIMENT, cell_states
from swarmcomm.runs.tracking import (
    CHECKPOINT_DIR,
    LAST_CHECKPOINT,
    experiment_id,
    load_checkpoint,
    search_all,
)

FORMAT = 1  # the newest format this version writes and reads
RUNS, SWEEPS, UNFINISHED = "runs", "sweeps", "unfinished"
ARCHIVE_LAYOUT = ((RUNS, "*.zip"), (SWEEPS, "*.json"), (UNFINISHED, "*.zip"))
IMPORTED_FROM, SOURCE_RUN_ID = IMPORTED_FROM_TAG, "source_run_id"
# Tags that only mean something in the store that wrote them.
STORE_TAGS = ("mlflow.parentRunId",)
POLICY_KEYS = ("config", "iteration", "env_steps", "policy")
FINAL_POLICY = f"{CHECKPOINT_DIR}/{LAST_CHECKPOINT}"  # where a run's final policy is read from
CHECKPOINT_ITERATION_TAG = "archived_checkpoint_iteration"  # an unfinished snapshot's checkpoint
METRICS_PER_BATCH, PARAMS_PER_BATCH, TAGS_PER_BATCH = 1000, 100, 100
FIXED_TIME = (1980, 1, 1, 0, 0, 0)  # zip entry times: the same run gives the same bytes


class ArchiveError(ValueError):
    """A bad archive file or a conflict with the store; the message names the file."""


@dataclass(frozen=True)
class RunRecord:
    """One finished run, as archived."""

    key: str
    experiment: str
    run_name: str
    status: str
    start_time: int  # ms since the epoch
    end_time: int | None
    source_run_id: str  # its id in the store where it trained
    parent_invocation: str | None  # the invocation of the sweep that trained it, if any
    params: dict[str, str]
    tags: dict[str, str]
    metrics: dict[str, dict[str, list]]  # name -> {"step", "value", "timestamp"} lists
    artifacts: dict[str, bytes]  # path in the run's artifacts -> content


@dataclass(frozen=True)
class InvocationRecord:
    """One recorded sweep invocation (its parent run and ``invocation.json``)."""

    invocation: str
    name: str
    experiment: str
    status: str
    start_time: int
    end_time: int | None
    tags: dict[str, str]
    record: dict

    @property
    def file_name(self) -> str:
        return f"{self.name}-{self.invocation}.json"


@dataclass
class ArchiveReport:
    written: list[str] = field(default_factory=list)  # files added, relative to the archive
    kept: list[str] = field(default_factory=list)  # runs whose file was there already
    unfinished: list[str] = field(default_factory=list)  # cells without a finished run
    snapshots: list[str] = field(default_factory=list)  # unfinished files (re)written


@dataclass
class ImportReport:
    runs: list[str] = field(default_factory=list)  # run keys created
    resumable: list[str] = field(default_factory=list)  # unfinished cells created (KILLED)
    present: list[str] = field(default_factory=list)  # run keys the store held already
    invocations: list[str] = field(default_factory=list)  # invocations created


# --- writing an archive ---------------------------------------------------------------------


def archive_sweeps(
    client: MlflowClient,
    names: Iterable[str],
    out: Path,
    experiment: str = SWEEP_EXPERIMENT,
    seeds: int | None = None,
    budget: str | None = None,
    log: Callable[[str], None] = lambda line: None,
    unfinished: bool = False,
) -> ArchiveReport:
    """Archive every finished cell of every recorded invocation of the named sweeps (those with
    ``seeds`` / ``budget`` when given; the experiment file's cells when none is recorded), and
    with ``unfinished`` a snapshot of every other cell that has a checkpoint."""
    report = ArchiveReport()
    cells: dict[str, Cell] = {}
    invocation_runs = []
    for name in names:
        recorded = [
            inv
            for inv in recorded_invocations(client, experiment, sweep_name(name))
            if (seeds is None or inv.sweep.seeds == seeds)
            and (budget is None or inv.sweep.budget == budget)
        ]
        sweeps = [inv.sweep for inv in recorded] or [load_sweep(name, seeds, budget)]
        invocation_runs += [inv.run_id for inv in recorded]
        for sweep in sweeps:
            cells.update((cell.key, cell) for cell in unique_cells(sweep))
    states = cell_states(client, experiment, list(cells.values()))
    finished, started = [], []
    for key, cell in cells.items():
        if states[key].status == "finished":
            finished.append(states[key].run_id)
            continue
        report.unfinished.append(f"{cell.sweep}/{cell.variant} seed {cell.seed}")
        if states[key].run_id and not states[key].never_started:
            started.append(states[key].run_id)
    _archive(client, finished, invocation_runs, Path(out), report, log)
    if unfinished:
        for run_id in started:
            _snapshot(client, run_id, Path(out), report, log)
    return report


def archive_runs(
    client: MlflowClient, run_ids: Iterable[str], out: Path, log: Callable[[str], None] = print
) -> ArchiveReport:
    """Archive the given runs (each must be FINISHED and carry a run key)."""
    report = ArchiveReport()
    _archive(client, list(run_ids), [], Path(out), report, log)
    return report


def _archive(
    client: MlflowClient,
    run_ids: list[str],
    invocation_runs: list[str],
    out: Path,
    report: ArchiveReport,
    log: Callable[[str], None],
) -> None:
    (out / RUNS).mkdir(parents=True, exist_ok=True)
    parents = set(invocation_runs)
    for run_id in run_ids:
        run = client.get_run(run_id)
        key = run.data.tags.get("run_key")
        if key is None or run.info.status != "FINISHED":
            raise ArchiveError(
                f"run {run_id} cannot be archived: only finished runs with a run key can "
                f"(status {run.info.status}, run key {key or 'none'})"
            )
        if parent := run.data.tags.get("mlflow.parentRunId"):
            parents.add(parent)
        path = out / RUNS / f"{key}.zip"
        (out / UNFINISHED / path.name).unlink(missing_ok=True)  # superseded by the finished run
        if path.exists():
            report.kept.append(key)
            archived = _archived_source(path)
            if archived not in (None, run.data.tags.get(SOURCE_RUN_ID, run_id)):
                log(
                    f"  kept {RUNS}/{path.name}: it holds run {archived}, not the store's run "
                    f"{run_id} of the same cell (an archive never rewrites a file)"
                )
            continue
        write_run_file(read_run(client, run_id), path)
        report.written.append(f"{RUNS}/{path.name}")
        log(f"  + {RUNS}/{path.name}  {run.data.tags.get('mlflow.runName', '')}")
    for parent in sorted(parents):
        record = read_invocation(client, parent)
        if record is None:
            continue
        path = out / SWEEPS / record.file_name
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            _write_atomically(path, _dumps(_invocation_json(record)).encode())
            report.written.append(f"{SWEEPS}/{path.name}")
            log(f"  + {SWEEPS}/{path.name}")


def _snapshot(
    client: MlflowClient, run_id: str, out: Path, report: ArchiveReport, log: Callable[[str], None]
) -> None:
    """Write (or refresh) ``unfinished/RUN_KEY.zip`` for a cell's unfinished run; nothing for
    a run without a checkpoint yet."""
    try:
        record = read_run(client, run_id, training_state=True)
    except ValueError:  # no checkpoint: nothing to continue from
        return
    path = out / UNFINISHED / f"{record.key}.zip"
    iteration = _checkpoint_iteration(record)
    if path.exists():
        old = read_run_file(path, finished=False)
        if (old.source_run_id, _checkpoint_iteration(old)) == (record.source_run_id, iteration):
            return  # no further checkpoint since the last snapshot
    path.parent.mkdir(parents=True, exist_ok=True)
    write_run_file(record, path)
    report.snapshots.append(f"{UNFINISHED}/{path.name}")
    log(f"  ~ {UNFINISHED}/{path.name}  {record.run_name} (checkpoint at iteration {iteration})")


def _checkpoint_iteration(record: "RunRecord") -> int:
    return int(record.tags.get(CHECKPOINT_ITERATION_TAG, "0"))


def _archived_source(path: Path) -> str | None:
    """The source run id recorded in a run file, or None when it cannot be read."""
    try:
        with zipfile.ZipFile(path) as archive:
            return json.loads(archive.read("run.json")).get("source_run_id")
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        return None


def read_run(client: MlflowClient, run_id: str, training_state: bool = False) -> RunRecord:
    """The record of a run: everything but its checkpoints, and its final policy (with
    ``training_state``: its whole last checkpoint, to continue training from)."""
    run = client.get_run(run_id)
    tags = {k: v for k, v in run.data.tags.items() if k not in STORE_TAGS}
    state = load_checkpoint(client, run_id)  # ValueError when it has none
    if training_state:
        tags[CHECKPOINT_ITERATION_TAG] = str(int(state["iteration"]))
    metrics = {}
    for name in sorted(run.data.metrics):
        history = sorted(
            client.get_metric_history(run_id, name), key=lambda m: (m.step, m.timestamp)
        )
        metrics[name] = {
            "step": [m.step for m in history],
            "value": [m.value for m in history],
            "timestamp": [m.timestamp for m in history],
        }
    artifacts = _download_artifacts(client, run_id)
    artifacts[FINAL_POLICY] = _state_bytes(state if training_state else _policy_only(state))
    parent_invocation = _invocation_of(client, run.data.tags.get("mlflow.parentRunId"))
    experiment = client.get_experiment(run.info.experiment_id).name
    return RunRecord(
        key=run.data.tags["run_key"],
        experiment=experiment,
        run_name=run.info.run_name or "",
        status=run.info.status,
        start_time=run.info.start_time,
        end_time=run.info.end_time,
        source_run_id=run.data.tags.get(SOURCE_RUN_ID, run_id),
        parent_invocation=parent_invocation,
        params=dict(run.data.params),
        tags=tags,
        metrics=metrics,
        artifacts=artifacts,
    )


def _invocation_of(client: MlflowClient, parent: str | None) -> str | None:
    """The invocation id of a cell's parent sweep run (None without one, or when it is gone)."""
    if not parent:
        return None
    try:
        return client.get_run(parent).data.tags.get("invocation")
    except MlflowException:
        return None


def _download_artifacts(client: MlflowClient, run_id: str) -> dict[str, bytes]:
    """Every artifact file of the run but those under ``checkpoints/``."""
    found: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory() as tmp:
        pending = [None]
        while pending:
            for item in client.list_artifacts(run_id, pending.pop()):
                if item.is_dir:
                    if item.path != CHECKPOINT_DIR:
                        pending.append(item.path)
                    continue
                local = client.download_artifacts(run_id, item.path, tmp)
                found[item.path] = Path(local).read_bytes()
    return found


def _policy_only(state: dict) -> dict:
    """The final policy of a checkpoint: a policy file's content."""
    return {k: state[k] for k in POLICY_KEYS}


def _state_bytes(state: dict) -> bytes:
    import torch

    buffer = io.BytesIO()
    torch.save(state, buffer)
    return buffer.getvalue()


def read_invocation(client: MlflowClient, run_id: str) -> InvocationRecord | None:
    """The record of a sweep invocation's parent run; None for a run that is not one."""
    run = client.get_run(run_id)
    tags = run.data.tags
    if tags.get("kind") != "sweep" or "invocation" not in tags:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        try:
            path = client.download_artifacts(run_id, RECORD, tmp)
        except Exception:  # noqa: BLE001 - a parent killed before its record was written
            return None
        record = json.loads(Path(path).read_text())
    return InvocationRecord(
        invocation=tags["invocation"],
        name=tags.get("sweep", record.get("name", "")),
        experiment=client.get_experiment(run.info.experiment_id).name,
        status=run.info.status,
        start_time=run.info.start_time,
        end_time=run.info.end_time,
        tags={k: v for k, v in tags.items() if k not in STORE_TAGS},
        record=record,
    )


def write_run_file(record: RunRecord, path: Path) -> None:
    """Write ``record`` to ``path`` (a zip file), atomically: a killed archive leaves no
    half-written file."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        _add(archive, "run.json", _dumps(_run_json(record)).encode())
        _add(archive, "metrics.json", _dumps(record.metrics).encode())
        for name, content in sorted(record.artifacts.items()):
            _add(archive, f"artifacts/{name}", content)
    _write_atomically(path, buffer.getvalue())


def _run_json(record: RunRecord) -> dict:
    return {
        "format": FORMAT,
        "run_key": record.key,
        "experiment": record.experiment,
        "run_name": record.run_name,
        "status": record.status,
        "start_time": record.start_time,
        "end_time": record.end_time,
        "source_run_id": record.source_run_id,
        "parent_invocation": record.parent_invocation,
        "params": record.params,
        "tags": record.tags,
    }


def _invocation_json(record: InvocationRecord) -> dict:
    return {
        "format": FORMAT,
        "invocation": record.invocation,
        "name": record.name,
        "experiment": record.experiment,
        "status": record.status,
        "start_time": record.start_time,
        "end_time": record.end_time,
        "tags": record.tags,
        "record": record.record,
    }


def _add(archive: zipfile.ZipFile, name: str, content: bytes) -> None:
    info = zipfile.ZipInfo(name, FIXED_TIME)
    info.compress_type = zipfile.ZIP_DEFLATED
    archive.writestr(info, content, compresslevel=9)


def _dumps(obj) -> str:
    return json.dumps(obj, sort_keys=True, indent=1)


def _write_atomically(path: Path, content: bytes) -> None:
    partial = path.with_name(f".{path.name}.partial")
    partial.write_bytes(content)
    os.replace(partial, path)


# --- reading an archive ---------------------------------------------------------------------


def read_run_file(path: Path, finished: bool = True) -> RunRecord:
    """The record in a run file (a finished run's, or with ``finished=False`` an unfinished
    snapshot's); `ArchiveError` naming the file when it cannot be used."""
    try:
        with zipfile.ZipFile(path) as archive:
            damaged = archive.testzip()
            if damaged is not None:
                raise ArchiveError(f"{path}: damaged ({damaged} fails its checksum)")
            run = json.loads(archive.read("run.json"))
            _check_format(path, run)
            metrics = json.loads(archive.read("metrics.json"))
            artifacts = {
                name.removeprefix("artifacts/"): archive.read(name)
                for name in archive.namelist()
                if name.startswith("artifacts/") and not name.endswith("/")
            }
    except ArchiveError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError) as error:
        raise ArchiveError(f"{path}: not a complete run archive (truncated?): {error}") from None
    except KeyError as error:
        raise ArchiveError(f"{path}: not a run archive: {error.args[0]}") from None
    except (ValueError, UnicodeDecodeError) as error:
        raise ArchiveError(f"{path}: unreadable record: {error}") from None
    except OSError as error:
        raise ArchiveError(f"{path}: cannot be read: {error.strerror or error}") from None
    try:
        record = RunRecord(
            key=str(run["run_key"]),
            experiment=str(run["experiment"]),
            run_name=str(run["run_name"]),
            status=str(run["status"]),
            start_time=int(run["start_time"]),
            end_time=None if run["end_time"] is None else int(run["end_time"]),
            source_run_id=str(run["source_run_id"]),
            parent_invocation=run["parent_invocation"],
            params={str(k): str(v) for k, v in run["params"].items()},
            tags={str(k): str(v) for k, v in run["tags"].items()},
            metrics=_checked_metrics(metrics),
            artifacts=artifacts,
        )
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise ArchiveError(f"{path}: malformed record ({type(error).__name__}: {error})") from None
    if path.stem != record.key:
        raise ArchiveError(f"{path}: named after run key {path.stem} but holds {record.key}")
    if finished and record.status != "FINISHED":
        raise ArchiveError(f"{path}: holds a {record.status} run; {RUNS}/ holds finished ones")
    if not finished and CHECKPOINT_ITERATION_TAG not in record.tags:
        raise ArchiveError(f"{path}: not an unfinished snapshot (no checkpoint iteration)")
    if FINAL_POLICY not in artifacts:
        raise ArchiveError(f"{path}: holds no final policy ({FINAL_POLICY})")
    return record


def _checked_metrics(metrics: dict) -> dict[str, dict[str, list]]:
    for name, history in metrics.items():
        lengths = {len(history[column]) for column in ("step", "value", "timestamp")}
        if len(lengths) != 1:
            raise ValueError(f"metric {name}: its step, value and timestamp lists differ in length")
    return metrics


def read_invocation_file(path: Path) -> InvocationRecord:
    try:
        data = json.loads(path.read_text())
        _check_format(path, data)
        return InvocationRecord(
            invocation=str(data["invocation"]),
            name=str(data["name"]),
            experiment=str(data["experiment"]),
            status=str(data["status"]),
            start_time=int(data["start_time"]),
            end_time=None if data["end_time"] is None else int(data["end_time"]),
            tags={str(k): str(v) for k, v in data["tags"].items()},
            record=dict(data["record"]),
        )
    except ArchiveError:
        raise
    except OSError as error:
        raise ArchiveError(f"{path}: cannot be read: {error.strerror or error}") from None
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError) as error:
        raise ArchiveError(f"{path}: not a complete sweep record (truncated?): {error}") from None


def _check_format(path: Path, data: dict) -> None:
    version = data.get("format") if isinstance(data, dict) else None
    if not isinstance(version, int) or version < 1:
        raise ArchiveError(f"{path}: no archive format version inside")
    if version > FORMAT:
        raise ArchiveError(
            f"{path}: written in archive format {version} by a newer swarmcomm; this one reads "
            f"format {FORMAT} (upgrade swarmcomm to import it)"
        )


@dataclass(frozen=True)
class ArchiveFiles:
    runs: list[Path]  # finished runs
    sweeps: list[Path]  # sweep invocations
    unfinished: list[Path]  # snapshots of unfinished cells


def archive_files(source: Path) -> ArchiveFiles:
    """The files of an archive folder (or a single finished run's file)."""
    source = Path(source)
    if source.is_file():
        return ArchiveFiles([source], [], [])
    if not source.is_dir():
        raise ArchiveError(f"{source}: no such archive folder")
    files = ArchiveFiles(
        *(sorted((source / name).glob(pattern)) for name, pattern in ARCHIVE_LAYOUT)
    )
    if not (files.runs or files.sweeps or files.unfinished):
        raise ArchiveError(f"{source}: no archived runs (expected {RUNS}/*.zip)")
    return files


# --- importing ------------------------------------------------------------------------------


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
    todo, resumable = [], []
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
            finished = any(run.info.status == "FINISHED" for run in found)
            (report.present if finished else report.runs).append(record.key)
            if not finished:
                todo.append(record)
        elif (record.experiment, record.key) not in archived and not _taken_as_far(found, record):
            resumable.append(record)
    parents = _ensure_invocations(client, invocations, report, log)
    label = str(source)
    for record in todo:
        _create_run(client, record, parents.get(record.parent_invocation), label)
        log(f"  + {record.key}  {record.run_name}")
    for record in resumable:
        parent = parents.get(record.parent_invocation)
        iteration = _checkpoint_iteration(record)
        why = (
            f"unfinished where it trained (checkpoint at iteration {iteration}); imported "
            "from an archive: the next sweep resumes it"
        )
        tags = {"attempts": "0", REASON_TAG: why}
        _create_run(client, record, parent, label, status="KILLED", tags=tags)
        report.resumable.append(record.key)
        log(
            f"  ~ {record.key}  {record.run_name} (to resume from iteration "
            f"{_checkpoint_iteration(record)})"
        )
    return report


def _taken_as_far(runs: list, record: RunRecord) -> bool:
    """Has the store finished this cell, or trained a run of it at least as far?"""
    return any(
        run.info.status == "FINISHED"
        or int(run.data.tags.get("iteration", "0")) >= _checkpoint_iteration(record)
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
        IMPORTED_FROM: label,
        SOURCE_RUN_ID: record.source_run_id,
        **(tags or {}),
    }
    if parent:
        tags["mlflow.parentRunId"] = parent
    exp_id = experiment_id(client, record.experiment)
    run = client.create_run(
        exp_id, start_time=record.start_time, tags=tags, run_name=record.run_name or None
    )
    run_id = run.info.run_id
    try:
        params = [Param(k, v) for k, v in sorted(record.params.items())]
        for start in range(0, len(params), PARAMS_PER_BATCH):
            client.log_batch(run_id, params=params[start : start + PARAMS_PER_BATCH])
        metrics = [
            Metric(name, float(value), int(timestamp), int(step))
            for name, history in record.metrics.items()
            for step, value, timestamp in zip(
                history["step"], history["value"], history["timestamp"], strict=True
            )
        ]
        for start in range(0, len(metrics), METRICS_PER_BATCH):
            client.log_batch(run_id, metrics=metrics[start : start + METRICS_PER_BATCH])
        with tempfile.TemporaryDirectory() as tmp:
            for name, content in record.artifacts.items():
                path = Path(tmp) / name
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(content)
            client.log_artifacts(run_id, tmp)
        client.set_terminated(run_id, status, end_time=record.end_time)
    except BaseException:
        client.delete_run(run_id)
        raise
    return run_id
