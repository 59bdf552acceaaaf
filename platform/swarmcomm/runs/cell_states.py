"""What the store says of each cell of a sweep: finished, running, stopped, failed, dead or
pending (see `swarmcomm.runs.sweep` for what a launcher does with each)."""

import time
from dataclasses import dataclass

from mlflow.entities import Run
from mlflow.tracking import MlflowClient

from swarmcomm.learn import TrainConfig
from swarmcomm.runs.liveness import holder_alive, holder_name
from swarmcomm.runs.registry import Cell, run_key
from swarmcomm.runs.stopping import STOPPED_BY_TAG
from swarmcomm.runs.tracking import experiment_id, search_all

SWEEP_EXPERIMENT = "sweeps"
REASON_TAG = "failure_reason"
IMPORTED_FROM_TAG = "imported_from"  # set on a run recreated from an archive (`runs.archive`)
CONTINUED_FROM_TAG = "continued_from"  # the shorter run a run continued (`shorter_run`)
NEVER_STARTED_TAG = "never_started"  # a FAILED run recording a cell that failed before its run
STATUSES = ("finished", "running", "stopped", "failed", "dead", "pending")  # of `CellState`


@dataclass
class CellState:
    """What the store says about one cell."""

    status: str  # one of STATUSES
    run_id: str | None = None
    attempts: int = 0
    iterations: int = 0
    latest_return: float | None = None
    reason: str | None = None  # why its run failed, when it did
    never_started: bool = False  # its latest run only records a failure before training
    imported_from: str | None = None  # the archive its run was imported from, if it was
    continued_from: str | None = None  # the shorter run its run continued, if it did
    worker: str | None = None  # "HOST pid PID" of the process training it, while running


def cell_run_name(sweep: str, variant: str, seed: int | str, key: str) -> str:
    """A cell run's name in the MLflow browser, unique within a store and readable: the sweep
    (part) and variant it belongs to, its seed, and the start of its run key (the same sweep at
    another budget is another cell), e.g. ``edge-history/h2/s0 #3f2a91``."""
    return f"{sweep}/{variant}/s{seed} #{key[:6]}"


def cell_states(
    client: MlflowClient, experiment: str, cells: list[Cell], now: float | None = None
) -> dict[str, CellState]:
    """The state of every cell, from the runs tagged with its run key."""
    now = time.time() if now is None else now
    query = "tags.kind = 'cell'"
    if len(cells) == 1:
        query += f" and tags.run_key = '{cells[0].key}'"
    by_key: dict[str, list[Run]] = {}
    for run in search_all(client, [experiment_id(client, experiment)], query):
        key = run.data.tags.get("run_key")
        if key:
            by_key.setdefault(key, []).append(run)
    return {cell.key: _state(by_key.get(cell.key, []), now) for cell in cells}


def _state(runs: list[Run], now: float) -> CellState:
    if not runs:
        return CellState("pending")
    finished = [r for r in runs if r.info.status == "FINISHED"]
    run = finished[0] if finished else max(runs, key=lambda r: r.info.start_time)
    status = {"FINISHED": "finished", "RUNNING": "running", "SCHEDULED": "running"}.get(
        run.info.status, "failed"
    )
    if run.info.status == "KILLED" and STOPPED_BY_TAG in run.data.tags:
        status = "stopped"
    if status == "running" and not holder_alive(run.data.tags, run.info.start_time, now):
        status = "dead"
    return CellState(
        status=status,
        run_id=run.info.run_id,
        attempts=int(run.data.tags.get("attempts", "1")),
        iterations=int(run.data.tags.get("iteration", "0")),
        latest_return=run.data.metrics.get("return_mean"),
        reason=run.data.tags.get(REASON_TAG) if status != "finished" else None,
        never_started=run.data.tags.get(NEVER_STARTED_TAG) == "true",
        imported_from=run.data.tags.get(IMPORTED_FROM_TAG),
        continued_from=run.data.tags.get(CONTINUED_FROM_TAG),
        worker=holder_name(run.data.tags) if status == "running" else None,
    )


def shorter_run(client: MlflowClient, experiment: str, config: TrainConfig) -> Run | None:
    """The finished run a cell of ``config`` can continue (`swarmcomm.runs.train.continue_run`):
    of the same config but for fewer iterations, the one with the most, holding its whole
    training state (a run imported from an archive holds its policy only). None if none."""
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return None
    candidates = []
    for run in search_all(client, [exp.experiment_id], "attributes.status = 'FINISHED'"):
        iterations = int(run.data.params.get("iterations", "0") or 0)
        if not 0 < iterations < config.iterations or IMPORTED_FROM_TAG in run.data.tags:
            continue
        if run.data.tags.get("run_key") == run_key(config.with_overrides(iterations=iterations)):
            candidates.append((iterations, run.info.start_time, run))
    return max(candidates, key=lambda c: c[:2])[2] if candidates else None
