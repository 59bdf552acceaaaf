"""Writing an archive: a store's finished runs (and snapshots of its unfinished cells) as files."""

import io
import json
import tempfile
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

from mlflow.entities import Run
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from swarmcomm.runs.archive.files import (
    CHECKPOINT_ITERATION_TAG,
    FINAL_POLICY,
    RUNS,
    SOURCE_RUN_ID,
    SWEEPS,
    UNFINISHED,
    ArchiveError,
    InvocationRecord,
    RunRecord,
    checkpoint_iteration,
    read_run_file,
    write_invocation_file,
    write_run_file,
)
from swarmcomm.runs.baselines import BASELINE_KIND, baseline_run_ids
from swarmcomm.runs.cell_states import SWEEP_EXPERIMENT, cell_states
from swarmcomm.runs.invocations import RECORD, recorded_invocations
from swarmcomm.runs.registry import Cell, load_sweep, sweep_name, unique_cells
from swarmcomm.runs.tracking import (
    CHECKPOINT_DIR,
    EVALUATION_PREFIX,
    load_checkpoint,
)

# Tags that only mean something in the store that wrote them.
STORE_TAGS = ("mlflow.parentRunId",)
POLICY_KEYS = ("config", "iteration", "env_steps", "policy")


@dataclass
class ArchiveReport:
    written: list[str] = field(default_factory=list)  # files added, relative to the archive
    kept: list[str] = field(default_factory=list)  # runs whose file was there already
    extended: list[str] = field(default_factory=list)  # run files that gained later records
    unfinished: list[str] = field(default_factory=list)  # cells without a finished run
    snapshots: list[str] = field(default_factory=list)  # unfinished files (re)written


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
    ``seeds`` / ``budget`` when given; the experiment file's cells when none is recorded), the
    store's baseline evaluations (`swarmcomm.runs.baselines`), and with ``unfinished`` a
    snapshot of every other cell that has a checkpoint."""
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
    _archive(client, finished + baseline_run_ids(client), invocation_runs, Path(out), report, log)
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
            archived = _archived_source(path)
            if archived not in (None, run.data.tags.get(SOURCE_RUN_ID, run_id)):
                report.kept.append(key)
                log(
                    f"  kept {RUNS}/{path.name}: it holds run {archived}, not the store's run "
                    f"{run_id} of the same cell (an archive never rewrites a file)"
                )
            elif added := _extend(client, run, path):
                report.extended.append(f"{RUNS}/{path.name}")
                log(f"  ^ {RUNS}/{path.name}  {run.data.tags.get('mlflow.runName', '')} ({added})")
            else:
                report.kept.append(key)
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
            write_invocation_file(record, path)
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
    iteration = checkpoint_iteration(record)
    if path.exists():
        old = read_run_file(path, finished=False)
        if (old.source_run_id, checkpoint_iteration(old)) == (record.source_run_id, iteration):
            return  # no further checkpoint since the last snapshot
    path.parent.mkdir(parents=True, exist_ok=True)
    write_run_file(record, path)
    report.snapshots.append(f"{UNFINISHED}/{path.name}")
    log(f"  ~ {UNFINISHED}/{path.name}  {record.run_name} (checkpoint at iteration {iteration})")


def _extend(client: MlflowClient, run: Run, path: Path) -> str:
    """Add to the run file at ``path`` what its run recorded after it was archived: metrics and
    artifacts the file lacks (an evaluation on other swarm sizes, say), and the later points of
    its evaluations (`later_points`: an evaluation made again). What the file held stays as it
    was. Returns what was added ("12 metrics, 1 artifact"), "" when nothing was."""
    run_id = run.info.run_id
    old = read_run_file(path)
    metrics = {
        name: metric_history(client, run_id, name)
        for name in run.data.metrics
        if name not in old.metrics
    }
    for name in run.data.metrics:
        if name in old.metrics and name.startswith(EVALUATION_PREFIX):
            later = later_points(old.metrics[name], metric_history(client, run_id, name))
            if later["step"]:
                metrics[name] = merged_history(old.metrics[name], later)
    paths = [p for p in artifact_paths(client, run_id) if p not in old.artifacts]
    if not metrics and not paths:
        return ""
    record = replace(
        old,
        metrics={**old.metrics, **metrics},
        artifacts={**old.artifacts, **_download(client, run_id, paths)},
    )
    write_run_file(record, path)
    return added_text(len(metrics), len(paths))


def later_points(held: dict[str, list], history: dict[str, list]) -> dict[str, list]:
    """The points of ``history`` (``{"step", "value", "timestamp"}`` lists) that ``held`` lacks,
    by step and time: what a metric recorded again after ``held`` was taken."""
    seen = set(zip(held["step"], held["timestamp"], strict=True))
    keep = [
        i for i, point in enumerate(zip(history["step"], history["timestamp"], strict=True))
        if point not in seen
    ]  # fmt: skip
    return {column: [history[column][i] for i in keep] for column in ("step", "value", "timestamp")}


def merged_history(held: dict[str, list], later: dict[str, list]) -> dict[str, list]:
    """``held`` and its ``later`` points, in step order (then time), as `_history` orders them."""
    points = sorted(zip(*(held[c] + later[c] for c in ("step", "timestamp", "value")), strict=True))
    return {
        "step": [p[0] for p in points],
        "value": [p[2] for p in points],
        "timestamp": [p[1] for p in points],
    }


def added_text(metrics: int, artifacts: int) -> str:
    """ "added 12 metrics, 1 artifact"."""
    parts = [f"{metrics} metric{'s' * (metrics != 1)}"] if metrics else []
    parts += [f"{artifacts} artifact{'s' * (artifacts != 1)}"] if artifacts else []
    return "added " + ", ".join(parts)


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
    metrics = {name: metric_history(client, run_id, name) for name in sorted(run.data.metrics)}
    artifacts = _download(client, run_id, artifact_paths(client, run_id))
    if tags.get("kind") != BASELINE_KIND:  # a baseline's controller is no policy
        state = load_checkpoint(client, run_id)  # ValueError when it has none
        if training_state:
            tags[CHECKPOINT_ITERATION_TAG] = str(int(state["iteration"]))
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


def metric_history(client: MlflowClient, run_id: str, name: str) -> dict[str, list]:
    """A metric's whole history as the archive holds it, in step order."""
    history = sorted(client.get_metric_history(run_id, name), key=lambda m: (m.step, m.timestamp))
    return {
        "step": [m.step for m in history],
        "value": [m.value for m in history],
        "timestamp": [m.timestamp for m in history],
    }


def artifact_paths(client: MlflowClient, run_id: str) -> list[str]:
    """The path of every artifact file of the run but those under ``checkpoints/``."""
    paths, pending = [], [None]
    while pending:
        for item in client.list_artifacts(run_id, pending.pop()):
            if not item.is_dir:
                paths.append(item.path)
            elif item.path != CHECKPOINT_DIR:
                pending.append(item.path)
    return paths


def _download(client: MlflowClient, run_id: str, paths: list[str]) -> dict[str, bytes]:
    """Path -> content of the given artifact files of the run."""
    with tempfile.TemporaryDirectory() as tmp:
        return {p: Path(client.download_artifacts(run_id, p, tmp)).read_bytes() for p in paths}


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
