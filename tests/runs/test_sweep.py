"""Sweeps against a real MLflow sqlite store and real worker processes."""

import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import pytest
from mlflow.tracking import MlflowClient

from helpers import client_for
from swarmcomm.runs import stopping
from swarmcomm.runs.executors import LocalExecutor
from swarmcomm.runs.registry import load_sweep, unique_cells
from swarmcomm.runs.sweep import (
    MAX_POLL_S,
    POLL_COST_SHARE,
    POLL_S,
    SETTLE_POLL_S,
    _Driver,
    poll_interval,
    run_sweep,
    schedule,
)

SMOKE_FAST = """
description = "two tiny cells"
budget = "smoke"
seeds = 2
[grid]
task = ["edge"]
protocol = ["2d"]
history = [2]
"""


def create_store(store: Path) -> None:
    """Create the sqlite schema before a sweep process starts: this test polls the store while
    the sweep runs, and two processes' first use of a fresh store race on its migration."""
    (store / "results").mkdir(parents=True, exist_ok=True)
    client_for(store).search_experiments()


def cell_runs(client: MlflowClient) -> list:
    experiment = client.get_experiment_by_name("sweeps")
    return client.search_runs([experiment.experiment_id], filter_string="tags.kind = 'cell'")


def finished_per_key(client: MlflowClient) -> Counter:
    return Counter(r.data.tags["run_key"] for r in cell_runs(client) if r.info.status == "FINISHED")


def test_sweep_trains_every_cell_once_and_a_rerun_trains_nothing(store):
    (store / "experiments" / "tiny.toml").write_text(SMOKE_FAST)
    sweep = load_sweep("tiny")
    executor = LocalExecutor(2)
    try:
        assert run_sweep(sweep, executor)["finished"] == 2
        client = client_for(store)
        assert finished_per_key(client) == Counter({c.key: 1 for c in unique_cells(sweep)})
        runs_before = len(cell_runs(client))
        assert run_sweep(sweep, executor)["finished"] == 2
        assert len(cell_runs(client)) == runs_before
    finally:
        executor.shutdown()
    parents = [
        r
        for r in client.search_runs(
            [client.get_experiment_by_name("sweeps").experiment_id], "tags.kind = 'sweep'"
        )
    ]
    assert len(parents) == 1
    assert all(
        r.data.tags["mlflow.parentRunId"] == parents[0].info.run_id for r in cell_runs(client)
    )


def test_cells_are_scheduled_seed_major(store):
    """A sweep cut short holds equal seeds of every variant: all seed-0 cells run first."""
    (store / "experiments" / "grid.toml").write_text(
        SMOKE_FAST.replace("seeds = 2", "seeds = 3").replace('["2d"]', '["2d", "1d", "sensor"]')
    )
    order = [(c.seed, c.variant) for c in schedule(unique_cells(load_sweep("grid")))]
    assert order == [(seed, v) for seed in range(3) for v in ("2d", "1d", "sensor")]


def test_a_failing_cell_is_isolated_and_reported(store):
    (store / "experiments" / "mixed.toml").write_text(
        SMOKE_FAST.replace(
            "history = [2]", "history = [2]\niterations = [6]\nvalue_lr = [0.001, 1e12]"
        ).replace("seeds = 2", "seeds = 1")
    )
    executor = LocalExecutor(2)
    try:
        counts = run_sweep(load_sweep("mixed"), executor, retries=1)
    finally:
        executor.shutdown()
    assert counts == Counter({"finished": 1, "failed": 1})
    client = client_for(store)
    failed = [r for r in cell_runs(client) if r.info.status == "FAILED"]
    assert len(failed) == 1  # resumed in place by its one retry, and failed again
    assert failed[0].data.tags["attempts"] == "2"
    assert "non-finite" in failed[0].data.tags["failure_reason"]
    artifacts = {a.path for a in client.list_artifacts(failed[0].info.run_id)}
    assert "failure.json" in artifacts


@pytest.mark.slow
def test_sweep_resumes_after_kill_9(store):
    (store / "experiments" / "four.toml").write_text(
        SMOKE_FAST.replace('protocol = ["2d"]', 'protocol = ["2d", "sensor"]')
    )
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    command = [
        sys.executable,
        "-m",
        "swarmcomm.cli",
        "sweep",
        "four",
        "--workers",
        "2",
        "--budget",
        "smoke",
    ]
    create_store(store)
    first = subprocess.Popen(
        command,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline:  # kill once at least one cell has started training
        time.sleep(1)
        assert first.poll() is None, "the sweep ended before it could be killed"
        if _has_sweeps(store) and cell_runs(client_for(store)):
            break
    os.kill(first.pid, signal.SIGKILL)
    first.wait()
    second = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr[-2000:]
    client = client_for(store)
    keys = {c.key for c in unique_cells(load_sweep("four", budget_name="smoke"))}
    assert finished_per_key(client) == Counter({key: 1 for key in keys})


def test_a_restart_after_kill_9_of_the_whole_group_resumes_at_once(store):
    """Workers killed with their sweep leave RUNNING runs with fresh heartbeats; their process
    ids show they are gone, so the restart resumes them without waiting for the heartbeat."""
    from swarmcomm.runs.liveness import HEARTBEAT_TAG, STALE_AFTER_S

    (store / "experiments" / "slow.toml").write_text(
        SMOKE_FAST.replace(
            "history = [2]", "history = [2]\niterations = [8]\nepisode_steps = [300]"
        )
    )
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    command = [sys.executable, "-m", "swarmcomm.cli", "sweep", "slow", "--workers", "2"]
    create_store(store)
    first = subprocess.Popen(
        command,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline:  # kill while a cell is part-way through its training
        time.sleep(0.5)
        assert first.poll() is None, "the sweep ended before it could be killed"
        running = [r for r in cell_runs(client_for(store))] if _has_sweeps(store) else []
        if any(int(r.data.tags.get("iteration", "0")) >= 2 for r in running):
            break
    os.killpg(first.pid, signal.SIGKILL)  # the sweep and its workers, at once
    first.wait()
    time.sleep(1)
    stranded = [r for r in cell_runs(client_for(store)) if r.info.status == "RUNNING"]
    assert stranded, "no run was left RUNNING by the kill"
    # A restart that waited for the heartbeats to go stale would take the runs up only after
    # this moment; however slow the machine, taking them up at once comes before it.
    stale_at = min(float(r.data.tags[HEARTBEAT_TAG]) for r in stranded) + STALE_AFTER_S
    second = subprocess.Popen(
        command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    while not all(_taken_up(client_for(store).get_run(r.info.run_id), r) for r in stranded):
        late = time.time() - stale_at
        assert late < 0, f"taken up no sooner than the heartbeats went stale ({late:+.0f} s)"
        time.sleep(0.5)
    assert second.wait(timeout=600) == 0, second.stderr.read()[-2000:]
    client = client_for(store)
    keys = {c.key for c in unique_cells(load_sweep("slow"))}
    assert finished_per_key(client) == Counter({key: 1 for key in keys})
    resumed = 0
    for run in stranded:  # resumed in the same run from its checkpoint, or, killed before its
        after = client.get_run(run.info.run_id)  # first one, recorded as such and retrained
        if after.info.status == "FINISHED":
            assert int(after.data.tags["resumed_from_iteration"]) >= 1
            resumed += 1
        else:
            assert "before its first checkpoint" in after.data.tags["failure_reason"]
    assert resumed >= 1  # the run killed at iteration >= 2 had a checkpoint
    for run in cell_runs(client):  # every iteration logged once: no repeats, no gaps
        if run.info.status == "FINISHED":
            steps = [m.step for m in client.get_metric_history(run.info.run_id, "return_mean")]
            assert sorted(steps) == list(range(1, 9)), steps


def _taken_up(now, stranded) -> bool:
    """Has a restart taken up a run left RUNNING (resumed by a new worker, or ended)?"""
    new_worker = now.data.tags.get("worker_pid") != stranded.data.tags.get("worker_pid")
    return now.info.status != "RUNNING" or new_worker


def _has_sweeps(store: Path) -> bool:
    try:
        return client_for(store).get_experiment_by_name("sweeps") is not None
    except Exception:  # the store may be mid-creation
        return False


@pytest.mark.slow
def test_smoke_sweep_on_a_real_local_ray_from_the_command_line(store, monkeypatch, capsys):
    """``platform sweep --backend ray`` starts a local Ray, trains every cell, shuts Ray down.
    Ray is in the dev extra: a broken install fails here rather than skipping."""
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")  # read by Ray on import
    import ray

    from swarmcomm.cli import main

    (store / "experiments" / "tiny.toml").write_text(SMOKE_FAST)
    try:
        assert main(["sweep", "tiny", "--backend", "ray", "--workers", "2"]) == 0
    finally:
        if ray.is_initialized():
            ray.shutdown()
            pytest.fail("the sweep left Ray running")
    assert capsys.readouterr().out.strip().endswith("sweep tiny: 2 finished, 0 failed of 2 cells")
    assert len(finished_per_key(client_for(store))) == 2


@pytest.mark.slow
def test_sweep_survives_kill_9_of_a_worker(store):
    (store / "experiments" / "four.toml").write_text(
        SMOKE_FAST.replace('protocol = ["2d"]', 'protocol = ["2d", "sensor"]')
    )
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    command = [sys.executable, "-m", "swarmcomm.cli", "sweep", "four", "--workers", "2"]
    create_store(store)
    sweep = subprocess.Popen(
        command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    victim = None
    deadline = time.time() + 120
    while victim is None and time.time() < deadline:
        time.sleep(0.5)
        if sweep.poll() is not None:
            pytest.fail(f"the sweep ended before a worker was found: {sweep.stderr.read()[-2000:]}")
        if _has_sweeps(store) and cell_runs(client_for(store)):
            workers = subprocess.run(
                ["pgrep", "-P", str(sweep.pid), "-f", "spawn_main"], capture_output=True, text=True
            ).stdout.split()
            victim = int(workers[0]) if workers else None
    assert victim is not None, "no worker process found"
    os.kill(victim, signal.SIGKILL)
    _, stderr = sweep.communicate(timeout=600)
    assert sweep.returncode == 0, stderr[-2000:]
    keys = {c.key for c in unique_cells(load_sweep("four"))}
    assert finished_per_key(client_for(store)) == Counter({key: 1 for key in keys})


@pytest.mark.slow
def test_a_sweep_without_a_terminal_prints_plain_progress_as_it_goes(store):
    (store / "experiments" / "tiny.toml").write_text(SMOKE_FAST)
    create_store(store)
    env = {**os.environ, "SWARMCOMM_RESULTS": str(store / "results")}
    env["SWARMCOMM_EXPERIMENTS"] = str(store / "experiments")
    process = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "sweep", "tiny", "--workers", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    first = process.stdout.readline()
    still_running = process.poll() is None
    rest = process.stdout.read()
    assert process.wait(timeout=300) == 0
    assert still_running and first.split(" ", 1)[1].startswith("tiny/default seed 0 started")
    lines = (first + rest).splitlines()
    assert any("tiny/default seed 0 finished: 2 iterations, return" in line for line in lines)
    assert any("tiny/default seed 1 started" in line for line in lines)
    assert any(line.split(" ", 1)[1].startswith("cells: ") for line in lines[:-1])
    assert lines[-1] == "sweep tiny: 2 finished, 0 failed of 2 cells"


def test_status_shows_the_recorded_invocation_and_a_resumed_runs_iteration(store, capsys):
    from swarmcomm.cli import main

    (store / "experiments" / "tiny.toml").write_text(SMOKE_FAST)
    executor = LocalExecutor(2)
    try:
        run_sweep(load_sweep("tiny", seeds=3), executor)  # the file says 2 seeds
    finally:
        executor.shutdown()
    capsys.readouterr()
    assert main(["status", "tiny"]) == 0
    out, err = capsys.readouterr()
    rows = out.strip().splitlines()[1:-1]
    assert [row.split()[2] for row in rows] == ["0", "1", "2"] and not err
    assert all(row.split()[3:5] == ["finished", "2"] for row in rows)

    run_id = rows[0].split()[-1]
    assert main(["train", "--resume", run_id, "--iterations", "4"]) == 0
    executor = LocalExecutor(1)
    try:
        run_sweep(load_sweep("tiny", seeds=1), executor)  # a second invocation
    finally:
        executor.shutdown()
    capsys.readouterr()
    assert main(["status", "tiny"]) == 0
    out, err = capsys.readouterr()
    assert "2 invocations of tiny are recorded; showing the latest, tiny · smoke · 1 seeds" in err
    assert len(out.strip().splitlines()) == 3
    assert main(["status", "tiny", "--seeds", "3"]) == 0
    out, _ = capsys.readouterr()
    first = next(row for row in out.splitlines() if row.endswith(run_id))
    assert first.split()[3:5] == ["finished", "4"]  # the resumed run's iteration, not 2


def test_a_cell_stopped_before_its_first_checkpoint_restarts_with_a_clear_record(store):
    (store / "experiments" / "tiny.toml").write_text(SMOKE_FAST.replace("seeds = 2", "seeds = 1"))
    sweep = load_sweep("tiny")
    cell = sweep.cells[0]
    client = client_for(store)
    create_store(store)
    from swarmcomm.runs.tracking import experiment_id

    tags = {"kind": "cell", "run_key": cell.key, "attempts": "1"}
    stopped = client.create_run(experiment_id(client, "sweeps"), tags=tags).info.run_id
    client.log_metric(stopped, "return_mean", 1.0, step=1)  # an iteration, but no checkpoint
    client.set_terminated(stopped, "KILLED")
    executor = LocalExecutor(1)
    try:
        assert run_sweep(sweep, executor)["finished"] == 1
    finally:
        executor.shutdown()
    old = client.get_run(stopped)
    assert old.info.status == "FAILED"
    assert "before its first checkpoint" in old.data.tags["failure_reason"]
    assert finished_per_key(client) == Counter({cell.key: 1})  # trained once, in a new run


def test_an_idle_launcher_polls_a_large_store_rarely_and_a_small_one_often():
    assert poll_interval(0.01, staked=[]) == POLL_S  # a small store: as before
    assert poll_interval(0.3, staked=[]) == pytest.approx(0.3 / POLL_COST_SHARE)  # ~12 s
    assert poll_interval(5.0, staked=[]) == MAX_POLL_S
    assert poll_interval(0.3, staked=["key"]) == SETTLE_POLL_S  # a claim awaits its second read


def test_a_waiting_launcher_wakes_when_its_worker_ends_a_cell_or_a_signal_asks_to_stop():
    with ThreadPoolExecutor(1) as pool:
        driver = SimpleNamespace(futures={"cell": pool.submit(time.sleep, 0.5)})
        began = time.monotonic()
        _Driver.wait(driver, 60.0)
        assert time.monotonic() - began < 5.0
    with stopping.handling():
        driver = SimpleNamespace(futures={})
        threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM)).start()
        began = time.monotonic()
        _Driver.wait(driver, 60.0)
        assert time.monotonic() - began < 5.0
        assert stopping.requested() == signal.SIGTERM
