"""The worker side of a sweep: one cell trained (or resumed) in a worker process or Ray task,
recorded as a child run of the sweep's, and a worker that ends with its launcher."""

import contextlib
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial

from mlflow.tracking import MlflowClient

from swarmcomm.learn import TrainConfig
from swarmcomm.learn.devices import set_kernel_paths
from swarmcomm.plugins import import_modules
from swarmcomm.runs import stopping
from swarmcomm.runs.cell_states import NEVER_STARTED_TAG, REASON_TAG, CellState, cell_run_name
from swarmcomm.runs.liveness import HEARTBEAT_TAG, holder_tags
from swarmcomm.runs.stopping import STOPPED_BY_TAG
from swarmcomm.runs.tracking import experiment_id, open_store


@dataclass(frozen=True)
class CellJob:
    """Everything a worker needs to train one cell (picklable, for processes and Ray)."""

    config: dict
    key: str
    sweep: str
    variant: str
    tracking_uri: str
    experiment: str
    parent_run_id: str
    resume_run_id: str | None
    attempt: int
    imports: tuple[str, ...] = ()  # the sweep's modules to import first (`Sweep.imports`)
    import_paths: tuple[str, ...] = ()
    continue_from: str | None = None  # a finished shorter run to continue (`shorter_run`)


def cell_tags(job: CellJob) -> dict[str, str]:
    """The tags that make a run the record of a cell (its key, sweep, variant, attempt), and
    its name."""
    seed = job.config.get("seed", 0)
    return {
        "mlflow.runName": cell_run_name(job.sweep, job.variant, seed, job.key),
        "kind": "cell",
        "run_key": job.key,
        "sweep": job.sweep,
        "variant": job.variant,
        "mlflow.parentRunId": job.parent_run_id,
        "attempts": str(job.attempt),
    }


# The run a worker process is training, so that its parent watchdog can mark it KILLED.
CURRENT_RUN: dict[str, str] = {}


def run_cell(job: CellJob) -> str:
    """Train (or resume) one cell; returns its run id. Runs inside a worker.

    A stop a signal asks for belongs to this cell: it stops this cell at its last checkpoint,
    and the worker's next cell (this one resumed, say) starts with none. In a Ray task this
    also turns the launcher's cancel (a SIGINT raised in the task) into that clean stop.
    """
    with stopping.handling(at_second=stopping.ignore):
        return _train_cell(job)


def _train_cell(job: CellJob) -> str:
    from swarmcomm.runs import train as runs_train  # torch: in workers, not in the readers

    def heartbeat(recorder_tags: Callable[[dict], None]):
        def progress(iteration: int, total: int, metrics: dict[str, float]) -> None:
            recorder_tags({HEARTBEAT_TAG: f"{time.time():.3f}"})  # the run sets "iteration"

        return progress

    import_modules(job.imports, job.import_paths)
    client = open_store(job.tracking_uri)
    CURRENT_RUN.update(tracking_uri=client.tracking_uri)
    if job.resume_run_id:
        CURRENT_RUN["run_id"] = job.resume_run_id
        _set_tags(client, job.resume_run_id, {"attempts": str(job.attempt), **holder_tags()})
        if STOPPED_BY_TAG in client.get_run(job.resume_run_id).data.tags:
            client.delete_tag(job.resume_run_id, STOPPED_BY_TAG)
        try:
            return runs_train.resume(
                job.resume_run_id,
                job.tracking_uri,
                progress=heartbeat(lambda t: _set_tags(client, job.resume_run_id, t)),
                device=job.config.get("device", "auto"),
                rollout_device=job.config.get("rollout_device", "cpu"),
            )
        except ValueError as error:
            if "no checkpoint" not in str(error):
                raise
            # Nothing to resume: say so on the old run, which stays as a FAILED record, and
            # train the cell from scratch in a new run.
            reason = "stopped before its first checkpoint; the cell was trained again in a new run"
            client.set_tag(job.resume_run_id, REASON_TAG, reason)
            client.set_terminated(job.resume_run_id, "FAILED")
    tags = {**cell_tags(job), **holder_tags()}
    holder: dict[str, str] = {}
    start = runs_train.train
    if job.continue_from:
        start = partial(runs_train.continue_run, job.continue_from)
    return start(
        TrainConfig.from_dict(job.config),
        job.tracking_uri,
        job.experiment,
        progress=heartbeat(lambda t: _set_tags(client, holder["run_id"], t)),
        tags=tags,
        on_start=lambda run_id: CURRENT_RUN.update(run_id=holder.setdefault("run_id", run_id)),
    )


def init_worker(kernel_paths: str = "native") -> None:
    """Initializer of a local worker process: it trains cells of ``kernel_paths`` (set before
    anything loads torch), ends with its launcher (`watch_parent`), and a signal stops its cell
    at its last checkpoint (`stopping.install`)."""
    set_kernel_paths(kernel_paths)
    watch_parent()
    stopping.install(at_second=stopping.ignore)


def watch_parent(poll_s: float = 1.0) -> None:
    """Worker initializer: exit when the sweep process dies, marking the current run KILLED.

    Without it, pool workers of a killed sweep would block forever on their task queue; with
    it, the next sweep sees a KILLED run at once and resumes it from its checkpoint.
    """
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        run_id = CURRENT_RUN.get("run_id")
        if run_id:
            # If this fails, the run is still found dead by its stale heartbeat.
            with contextlib.suppress(Exception):
                client = MlflowClient(tracking_uri=CURRENT_RUN["tracking_uri"])
                client.set_terminated(run_id, "KILLED")
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="watch-parent").start()


def _set_tags(client: MlflowClient, run_id: str, tags: dict[str, str]) -> None:
    for key, value in tags.items():
        client.set_tag(run_id, key, value)


def record_failure(
    client: MlflowClient, job: CellJob, state: CellState, error: BaseException
) -> CellState:
    """Put a worker's error on the cell's record; returns the cell's state after it.

    A cell without a run of its own gets a FAILED run saying why; a run left RUNNING by a worker
    that died without a word (killed, or its pool broke) is marked KILLED, so that it is resumed
    at once; either way the run counts this attempt.
    """
    reason = f"{type(error).__name__}: {error}"[:5000]
    if state.status == "running" and state.run_id:
        client.set_terminated(state.run_id, "KILLED")
        client.set_tag(state.run_id, "attempts", str(job.attempt))
        return CellState("failed", state.run_id, job.attempt, state.iterations, reason=reason)
    if state.status == "failed" and state.run_id and not state.never_started:
        if state.attempts < job.attempt:  # the worker failed before it could count the attempt
            client.set_tag(state.run_id, "attempts", str(job.attempt))
        if state.reason is None:
            client.set_tag(state.run_id, REASON_TAG, reason)
        return replace(
            state, attempts=max(state.attempts, job.attempt), reason=state.reason or reason
        )
    tags = {**cell_tags(job), REASON_TAG: reason, NEVER_STARTED_TAG: "true"}
    exp_id = experiment_id(client, job.experiment)
    name = f"{tags['mlflow.runName']} (failed to start)"
    tags["mlflow.runName"] = name
    run = client.create_run(exp_id, run_name=name, tags=tags)
    client.set_terminated(run.info.run_id, "FAILED")
    return CellState("failed", run.info.run_id, job.attempt, reason=reason, never_started=True)
