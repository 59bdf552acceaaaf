"""Resumable sweeps: every cell of a grid trained exactly once, recorded in MLflow.

State lives only in the MLflow store, so a sweep can be killed at any moment and started again,
and any number of sweep processes (launchers) may share one store: a launcher trains only the
cells it has claimed (`swarmcomm.runs.claims`), and waits for the cells that others hold.

- a cell whose run key has a FINISHED run is done and never trained again;
- a RUNNING run records the host and process that train it: on this host, a run whose process
  is gone is resumed at once; a run of another host is waited for while its heartbeat (a tag
  refreshed every iteration) is fresh, and resumed once it is stale;
- a FAILED or KILLED run is resumed from its last checkpoint (or restarted when it has none),
  at most ``retries`` more times;
- a run a signal stopped (SIGTERM, Ctrl-C: `swarmcomm.runs.stopping`) is resumed at once from
  its last checkpoint, on any host, and the stop does not count as a failed attempt;
- a cell that fails before its run exists (an unknown task in a worker, a module that does not
  import) gets a FAILED run of its own that records why (tag ``failure_reason``), so the store,
  ``platform status`` and the sweep's output all say it; it is tried again like any failure.

Each cell run is a child of the sweep's own MLflow run. Workers: a local process pool, or Ray
tasks (see `swarmcomm.runs.executors`).
"""

import os
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from mlflow.tracking import MlflowClient

from swarmcomm.runs import stopping
from swarmcomm.runs.cell_states import (
    SWEEP_EXPERIMENT,
    CellState,
    cell_states,
    shorter_run,
)
from swarmcomm.runs.cell_worker import CellJob, record_failure, run_cell
from swarmcomm.runs.claims import Claim, Claims
from swarmcomm.runs.invocations import record_invocation, settle_invocation
from swarmcomm.runs.liveness import stale_after_s
from swarmcomm.runs.registry import Cell, Sweep, unique_cells
from swarmcomm.runs.stopping import STOPPED_BY_TAG, SignalStop
from swarmcomm.runs.tracking import open_store

POLL_S = 2.0  # the shortest wait between two polls of the store
SETTLE_POLL_S = 0.5  # the wait while a claim awaits its second read (two launchers met)
MAX_POLL_S = 30.0  # the longest, and at most a quarter of the heartbeat timeout
POLL_COST_SHARE = 0.025  # at most this share of a core on polling an idle sweep
WAKE_S = 0.2  # how often a waiting launcher looks at its workers and for a stop signal
STOP_GRACE_S = 30.0  # how long a stopping launcher waits for its workers to stop their cells
RESUMABLE = ("pending", "stopped", "failed", "dead")  # the states a launcher may train


@dataclass
class SweepReport:
    """What a sweep's display shows: cells by state, timing, and what just happened."""

    counts: Counter
    elapsed_s: float
    eta_s: float | None
    events: tuple[str, ...] = ()  # cells started or ended since the last report
    running: tuple[str, ...] = ()  # "variant seed N: iteration I, return R" per running cell
    waiting: tuple[str, ...] = ()  # "variant seed N: held by HOST pid PID" per cell held elsewhere


def run_sweep(
    sweep: Sweep,
    executor,
    tracking_uri: str | None = None,
    experiment: str = SWEEP_EXPERIMENT,
    retries: int = 2,
    report: Callable[[SweepReport], None] | None = None,
) -> Counter:
    """Drive every unique cell of ``sweep`` to FINISHED (or out of retries).

    Any number of sweep processes may share the store: each trains only the cells it has
    claimed (`swarmcomm.runs.claims`) and waits for those other live launchers hold.
    ``executor`` runs `run_cell` jobs: ``submit(job) -> future``, ``max_workers``.
    Returns the final count of cell states.
    """
    client = open_store(tracking_uri)  # creates the store once, before any worker touches it
    parent = record_invocation(client, experiment, sweep)
    driver = _Driver(sweep, executor, client, experiment, retries, parent)
    try:
        with stopping.handling(at_second=driver.stop_now):
            while True:
                began = time.perf_counter()
                if driver.step(report):
                    break
                driver.wait(poll_interval(time.perf_counter() - began, driver.claims.staked()))
    finally:
        driver.claims.release_all()
    final = Counter(
        "finished" if s.status == "finished" else "failed"
        for s in cell_states(client, experiment, driver.cells).values()
    )
    keys = [cell.key for cell in driver.cells]
    if final["failed"] or not settle_invocation(client, experiment, parent, keys):
        client.set_terminated(parent, "FAILED")
    return final


def poll_interval(step_s: float, staked: list[str]) -> float:
    """Seconds until the next poll: `SETTLE_POLL_S` while a claim awaits its second read;
    otherwise long enough that a poll of a large store (reading every cell's runs: 0.3 s for a
    few hundred) costs at most `POLL_COST_SHARE` of a core, and at most `MAX_POLL_S` (and a
    quarter of `liveness.stale_after_s`, so that its claims' heartbeats stay fresh)."""
    if staked:
        return SETTLE_POLL_S
    longest = min(MAX_POLL_S, stale_after_s() / 4)  # each poll refreshes the claims' heartbeat
    return min(longest, max(POLL_S, step_s / POLL_COST_SHARE))


class _Driver:
    """One launcher's view of a sweep: its claims, its workers' futures, its display."""

    def __init__(
        self,
        sweep: Sweep,
        executor,
        client: MlflowClient,
        experiment: str,
        retries: int,
        parent: str,
    ) -> None:
        self.sweep, self.executor, self.client = sweep, executor, client
        self.experiment, self.retries, self.parent = experiment, retries, parent
        self.cells = schedule(unique_cells(sweep))
        self.by_key = {cell.key: cell for cell in self.cells}
        self.claims = Claims(client, experiment)
        self.futures: dict[str, object] = {}
        self.jobs: dict[str, CellJob] = {}
        self.gave_up: set[str] = set()
        self.durations: list[float] = []
        self.started_at: dict[str, float] = {}
        self.waited_for: set[str] = set()
        self.counts: Counter = Counter()
        self.start = time.time()

    def step(self, report: Callable[[SweepReport], None] | None) -> bool:
        """One poll: collect ended cells, settle and stake claims, start what was won, report.
        Returns whether the sweep is over; raises `SignalStop` once a signal stopped it."""
        if stopping.requested():
            self.stop(stopping.requested(), report)
        states = cell_states(self.client, self.experiment, self.cells)
        events = self._collect(states)
        theirs = self.claims.others(self.claims.live())
        for key in self.claims.staked():
            events += self._settle(key)
        for cell in self._free(states, theirs):
            if len(self.futures) + len(self.claims.staked()) >= self.executor.max_workers:
                break
            self.claims.stake(cell.key, _cell_name(cell))
            events += self._settle(cell.key)
        self.claims.heartbeat()
        waiting = self._held_elsewhere(states, theirs)
        events += [
            f"{_cell_name(self.by_key[key])} is trained by {holder}: waiting for it"
            for key, holder in waiting.items()
            if key not in self.waited_for
        ]
        self.waited_for = set(waiting)
        if report:
            report(self._report(states, waiting, events))
        return (
            not self.futures
            and not self.claims.held
            and not waiting
            and all(states[c.key].status == "finished" or c.key in self.gave_up for c in self.cells)
        )

    def wait(self, seconds: float) -> None:
        """Wait ``seconds`` for the next poll, or less: until one of our workers ends its cell or
        a signal asks to stop, so neither waits for a long poll interval."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not stopping.requested():
            if any(future.done() for future in self.futures.values()):
                return
            time.sleep(WAKE_S)

    def stop(self, signum: int, report: Callable[[SweepReport], None] | None) -> None:
        """A signal asked us to stop: our workers stop their cells at their last checkpoint, the
        cells' runs are marked stopped, our claims released; raises `SignalStop`."""
        name = SignalStop(signum).name
        if report:
            report(self._event(f"{name}: stopping the running cells at their last checkpoint"))
        self.executor.stop_workers()
        deadline = time.time() + STOP_GRACE_S
        while time.time() < deadline and not all(f.done() for f in self.futures.values()):
            time.sleep(0.2)
        for key, future in self.futures.items():
            state = cell_states(self.client, self.experiment, [self.by_key[key]])[key]
            if state.run_id and _stopped_here(state, future):
                self.client.set_tag(state.run_id, STOPPED_BY_TAG, name)
                self.client.set_terminated(state.run_id, "KILLED")
            self.claims.release(key, "stopped")
        stopped = len(self.futures)
        self.futures.clear()
        self.client.set_terminated(self.parent, "KILLED")
        if report:
            report(self._event(f"{name}: {stopped} running cells stopped"))
        raise SignalStop(signum)

    def stop_now(self, signum: int) -> None:
        """A second signal: end our workers and ourselves at once."""
        self.executor.kill_workers()
        os._exit(128 + signum)

    def _event(self, text: str) -> SweepReport:
        return SweepReport(self.counts, time.time() - self.start, None, (text,))

    def _collect(self, states: dict[str, CellState]) -> list[str]:
        """Record the cells our workers ended, then release their claims."""
        events = []
        for key, future in list(self.futures.items()):
            if not future.done():
                continue
            self.futures.pop(key)
            self.durations.append(time.time() - self.started_at.pop(key))
            ended = cell_states(self.client, self.experiment, [self.by_key[key]])[key]
            events.append(_ended(self.by_key[key], ended, future.exception()))
            job = self.jobs.pop(key)
            error = future.exception()
            if error is not None and not isinstance(error, SignalStop):
                states[key] = record_failure(self.client, job, ended, error)
            else:  # ended, or stopped by a signal to its worker alone: resumed at once
                states[key] = ended
            self.claims.release(key)  # only now: the run's end is in the store
        return events

    def _free(self, states: dict[str, CellState], theirs: dict[str, Claim]) -> list[Cell]:
        """Cells to claim: to train or retry, and neither ours nor held by another launcher."""
        free = []
        for cell in self.cells:
            state = states[cell.key]
            if (
                cell.key in self.futures
                or cell.key in self.claims.held
                or cell.key in self.gave_up
                or cell.key in theirs
                or state.status not in RESUMABLE
            ):
                continue
            if state.status in ("failed", "dead") and state.attempts > self.retries:
                self.gave_up.add(cell.key)
                continue
            free.append(cell)
        return free

    def _settle(self, key: str) -> list[str]:
        """Settle our staked claim on ``key``; once won, start the cell if it still needs it."""
        if self.claims.settle(key) != "won":
            return []
        cell = self.by_key[key]
        state = cell_states(self.client, self.experiment, [cell])[key]  # read after the win
        if state.status not in RESUMABLE:
            self.claims.release(key, "not needed")
            return []
        if state.status in ("failed", "dead") and state.attempts > self.retries:
            self.gave_up.add(key)
            self.claims.release(key, "not needed")
            return []
        return [self._start(cell, state)]

    def _start(self, cell: Cell, state: CellState) -> str:
        attempt = {"pending": 1, "stopped": state.attempts}.get(state.status, state.attempts + 1)
        resumable = state.status != "pending" and not state.never_started
        # A cell of a larger budget than a finished one of the same config takes that run on
        # from its end: what training it from scratch would give, for the extra iterations.
        source = None if resumable else shorter_run(self.client, self.experiment, cell.config)
        job = CellJob(
            cell.config.to_dict(),
            cell.key,
            cell.sweep,
            cell.variant,
            self.client.tracking_uri,
            self.experiment,
            self.parent,
            state.run_id if resumable else None,
            attempt,
            self.sweep.imports,
            self.sweep.import_paths,
            source.info.run_id if source else None,
        )
        self.jobs[cell.key] = job
        self.futures[cell.key] = self.executor.submit(run_cell, job, cell.config.kernel_paths)
        self.started_at[cell.key] = time.time()
        how = f"resumed (attempt {attempt})" if job.resume_run_id else "started"
        if source:
            through = source.data.params["iterations"]
            how = f"continued from iteration {through} of run {source.info.run_id}"
        return f"{_cell_name(cell)} {how}"

    def _held_elsewhere(
        self, states: dict[str, CellState], theirs: dict[str, Claim]
    ) -> dict[str, str]:
        """Run key -> who holds it, for unfinished cells another launcher or process trains."""
        held = {}
        for cell in self.cells:
            state = states[cell.key]
            if cell.key in self.futures or state.status == "finished":
                continue
            if cell.key in theirs:
                held[cell.key] = theirs[cell.key].holder
            elif state.status == "running" and cell.key not in self.claims.held:
                held[cell.key] = state.worker or "another process"
        return held

    def _report(
        self, states: dict[str, CellState], waiting: dict[str, str], events: list[str]
    ) -> SweepReport:
        counts = Counter(
            _display_status(
                states[c.key].status,
                c.key in self.futures or c.key in waiting,
                c.key in self.gave_up,
            )
            for c in self.cells
        )
        running = tuple(
            f"{_cell_name(self.by_key[key])}: iteration {states[key].iterations}, "
            f"return {_format_return(states[key].latest_return)}"
            for key in self.futures
        )
        held = tuple(
            f"{_cell_name(self.by_key[key])}: held by {holder}, iteration {states[key].iterations}"
            for key, holder in waiting.items()
        )
        self.counts = counts
        eta = _eta(counts, self.durations, self.executor.max_workers)
        return SweepReport(counts, time.time() - self.start, eta, tuple(events), running, held)


def _stopped_here(state: CellState, future) -> bool:
    """Did a cell's training end (or is it ending) because its launcher stopped it?"""
    error = future.exception() if future.done() else None
    if isinstance(error, SignalStop) or state.status in ("running", "dead", "stopped"):
        return True
    # A Ray task cancelled by its launcher ends with a KeyboardInterrupt in its run.
    return state.status == "failed" and (state.reason or "").startswith("KeyboardInterrupt")


def schedule(cells: list[Cell]) -> list[Cell]:
    """Seed-major order: every variant's seed 0, then every variant's seed 1, and so on.

    A sweep stopped part-way then holds the same number of seeds of every variant, which is
    what a comparison between variants needs.
    """
    return sorted(cells, key=lambda cell: cell.seed)  # stable: variants keep the file's order


def _cell_name(cell: Cell) -> str:
    return f"{cell.sweep}/{cell.variant} seed {cell.seed}"


def _format_return(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def _ended(cell: Cell, state: CellState, error: BaseException | None) -> str:
    if error is not None:
        return f"{_cell_name(cell)} failed: {type(error).__name__}: {error}"
    return (
        f"{_cell_name(cell)} finished: {state.iterations} iterations, "
        f"return {_format_return(state.latest_return)}"
    )


def _display_status(status: str, submitted: bool, gave_up: bool) -> str:
    if submitted:
        return "running"
    if gave_up:
        return "failed"
    return {"dead": "pending", "failed": "pending", "stopped": "pending"}.get(status, status)


def _eta(counts: Counter, durations: list[float], workers: int) -> float | None:
    if not durations:
        return None
    remaining = counts["pending"] + counts["running"]
    return remaining * (sum(durations) / len(durations)) / max(1, workers)
