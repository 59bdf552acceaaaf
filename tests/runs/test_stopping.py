"""SIGTERM (docker stop, a scheduler's time limit) and Ctrl-C stop a training cleanly: real
`platform` processes on a real sqlite store."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from helpers import client_for
from swarmcomm.learn import TrainConfig, Trainer
from swarmcomm.learn.config import budget
from swarmcomm.runs import stopping
from swarmcomm.runs.liveness import HEARTBEAT_TAG, HOST_TAG, PID_TAG, STALE_AFTER_S
from swarmcomm.runs.registry import load_sweep, unique_cells

# Each iteration of these cells takes about half a second here, so the signal finds both cells
# mid-run even when the second worker starts seconds after the first.
SLOW = """
budget = "smoke"
seeds = 1
[overrides]
iterations = 20
episode_steps = 300
checkpoint_every = 2
[grid]
task = ["edge"]
protocol = ["2d", "sensor"]
history = [2]
"""


def test_a_signal_mid_iteration_stops_it_at_the_next_step_and_the_process_trains_on():
    """The handler only notes a signal; the trainer raises the stop at its next stop point, in
    plain Python, so nothing in torch or numba is cut off half-way (a raise from the handler
    itself once came out as a numba SystemError, or left torch's grad mode off)."""
    config = TrainConfig.from_dict(
        {**budget("smoke"), "task": "edge", "protocol": "2d", "history": 2, "episode_steps": 30}
    )
    trainer = Trainer(config)
    trainer.stop_point = stopping.check
    simulate, steps = trainer.env.step, []

    def step_and_signal_at_the_tenth(action):
        steps.append(len(steps))
        if len(steps) == 10:
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs inside this step
        return simulate(action)

    trainer.env.step = step_and_signal_at_the_tenth
    with stopping.handling():
        with pytest.raises(stopping.SignalStop):
            trainer.iterate()
        assert len(steps) == 10  # stopped right after the step the signal arrived in
        assert trainer.iteration == 0
    assert torch.is_grad_enabled()
    trainer.env.step = simulate
    with stopping.handling():
        assert np.isfinite(trainer.iterate()["return_mean"])
    assert trainer.iteration == 1


def test_a_stop_asked_for_between_two_cells_stops_the_next_and_one_during_a_cell_ends_with_it():
    with stopping.handling(at_second=stopping.ignore):  # a worker, between cells
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)  # the handler runs in the main thread at the next bytecode
        with stopping.handling(at_second=stopping.ignore):  # its next cell
            assert stopping.requested() == signal.SIGTERM
        assert stopping.requested() is None  # the cell it stopped took it along


def env() -> dict[str, str]:
    """This test's environment (its store), for a child process."""
    return {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", *args],
        env=env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def runs_of(store, kind: str = "cell"):
    client = client_for(store)
    name = {"cell": "sweeps", "train": "swarmcomm", "tuning": "tuning"}[kind]
    experiment = client.get_experiment_by_name(name)
    if experiment is None:
        return []
    query = {"cell": "tags.kind = 'cell'", "train": "", "tuning": "tags.kind = 'trial'"}[kind]
    return client.search_runs([experiment.experiment_id], query)


def wait_until_training(store, process: subprocess.Popen, count: int, kind: str = "cell"):
    """Wait until ``count`` runs are past their second iteration (a checkpoint exists)."""
    deadline = time.time() + 300
    while time.time() < deadline:
        time.sleep(0.5)
        assert process.poll() is None, process.stderr.read()[-3000:]
        try:
            runs = runs_of(store, kind)
        except Exception:  # noqa: BLE001 - the store may be mid-creation
            continue
        if sum(int(r.data.tags.get("iteration", 0)) >= 2 for r in runs) >= count:
            return
    raise AssertionError("nothing trained past iteration 2 in 300 s")


def group_gone(pgid: int, within_s: float = 10.0) -> bool:
    """Has every process of the group (the launcher, its workers, multiprocessing's resource
    tracker) exited within ``within_s``?"""
    deadline = time.time() + within_s
    while time.time() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.parametrize(
    ("signum", "whole_group", "backend"),
    [
        (signal.SIGTERM, False, "local"),
        pytest.param(signal.SIGINT, True, "local", marks=pytest.mark.slow),
        pytest.param(signal.SIGTERM, False, "ray", marks=pytest.mark.slow),
    ],
    ids=["sigterm-to-the-launcher", "ctrl-c-to-the-group", "sigterm-to-a-ray-launcher"],
)
def test_a_signal_stops_a_sweep_cleanly_and_the_next_one_resumes_at_once(
    store, signum, whole_group, backend
):
    (store / "experiments" / "slow.toml").write_text(SLOW)
    launcher = start("sweep", "slow", "--workers", "2", "--backend", backend)
    wait_until_training(store, launcher, count=2)
    signalled = time.time()
    (os.killpg if whole_group else os.kill)(launcher.pid, signum)
    launcher.wait(timeout=60)
    took = time.time() - signalled
    err = launcher.stderr.read()
    assert launcher.returncode == 128 + signum, err[-3000:]
    assert f"stopped by {signal.Signals(signum).name}; run the same command to continue" in err
    assert "Traceback" not in err
    assert took < 20, f"stopping took {took:.0f} s"
    assert group_gone(launcher.pid), "a worker outlived its launcher"
    stopped = runs_of(store)
    why = {r.data.tags["run_key"]: r.data.tags.get("failure_reason") for r in stopped}
    assert {r.info.status for r in stopped} == {"KILLED"}, why
    assert {r.data.tags["stopped_by"] for r in stopped} == {signal.Signals(signum).name}
    status = subprocess.run(
        [sys.executable, "-m", "swarmcomm.cli", "status", "slow"],
        env=env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    summary = status.stdout.splitlines()[-1]
    assert summary.startswith("finished 0  running 0  stopped 2  failed 0"), status.stdout
    client = client_for(store)
    for run in stopped:  # as if the next sweep ran in a new container, under a new host name
        client.set_tag(run.info.run_id, HOST_TAG, "an-old-container")
    # Waiting for the heartbeats to go stale would resume them only after this moment.
    stale_at = min(float(r.data.tags[HEARTBEAT_TAG]) for r in stopped) + STALE_AFTER_S
    again = start("sweep", "slow", "--workers", "2")
    while any(r.info.status == "KILLED" for r in runs_of(store)):
        assert time.time() < stale_at, "not resumed before the heartbeats went stale"
        assert again.poll() is None, again.stderr.read()[-3000:]
        time.sleep(0.5)
    assert again.wait(timeout=600) == 0, again.stderr.read()[-3000:]
    runs = runs_of(store)
    keys = {c.key for c in unique_cells(load_sweep("slow"))}
    assert sorted(r.data.tags["run_key"] for r in runs) == sorted(keys)  # the same runs
    for run in runs:
        assert run.info.status == "FINISHED"
        assert int(run.data.tags["resumed_from_iteration"]) >= 2
        assert run.data.tags["attempts"] == "1"  # a stop is not a failed attempt
        assert "stopped_by" not in run.data.tags


def test_a_signal_to_a_worker_alone_stops_its_cell_and_the_sweep_resumes_and_finishes_it(
    store,
):
    """A stop belongs to the cell it stopped: the same worker trains the resumed cell through."""
    (store / "experiments" / "slow.toml").write_text(SLOW.replace('"2d", "sensor"', '"2d"'))
    launcher = start("sweep", "slow", "--workers", "1")
    wait_until_training(store, launcher, count=1)
    (run,) = runs_of(store)
    os.kill(int(run.data.tags[PID_TAG]), signal.SIGTERM)
    assert launcher.wait(timeout=300) == 0, launcher.stderr.read()[-3000:]
    (run,) = runs_of(store)
    assert run.info.status == "FINISHED"
    assert int(run.data.tags["resumed_from_iteration"]) >= 2
    assert run.data.tags["attempts"] == "1"


@pytest.mark.slow
def test_a_second_signal_stops_a_sweep_at_once(store):
    (store / "experiments" / "slow.toml").write_text(SLOW)
    launcher = start("sweep", "slow", "--workers", "2")
    wait_until_training(store, launcher, count=1)
    os.kill(launcher.pid, signal.SIGTERM)
    time.sleep(0.2)
    os.kill(launcher.pid, signal.SIGTERM)
    launcher.wait(timeout=20)
    assert launcher.returncode == 128 + signal.SIGTERM
    assert group_gone(launcher.pid)


@pytest.mark.slow
def test_sigterm_stops_platform_train_and_says_how_to_continue(store):
    train = ["train", "--budget", "smoke", "--iterations", "40"]
    process = start(*train)
    wait_until_training(store, process, count=1, kind="train")
    os.kill(process.pid, signal.SIGTERM)
    process.wait(timeout=60)
    err = process.stderr.read()
    assert process.returncode == 128 + signal.SIGTERM, err[-3000:]
    (run,) = runs_of(store, kind="train")
    assert run.info.status == "KILLED" and run.data.tags["stopped_by"] == "SIGTERM"
    hint = f"stopped by SIGTERM; continue with `platform train --resume {run.info.run_id}`"
    assert hint in err
    resumed = subprocess.run(
        [sys.executable, "-m", "swarmcomm.cli", "train", "--resume", run.info.run_id],
        env=env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert client_for(store).get_run(run.info.run_id).info.status == "FINISHED"


@pytest.mark.slow
def test_sigterm_stops_platform_tune_and_its_worker_processes(store):
    tune = ["tune", "edge", "--protocol", "2d", "--trials", "40", "--workers", "2"]
    process = start(*tune, "--budget", "smoke")
    wait_until_training(store, process, count=1, kind="tuning")
    os.kill(process.pid, signal.SIGTERM)
    process.wait(timeout=60)
    err = process.stderr.read()
    assert process.returncode == 128 + signal.SIGTERM, err[-3000:]
    assert "platform tune: stopped by SIGTERM; run the same command to continue" in err
    assert group_gone(process.pid), "a tuning worker outlived its parent"
    client = client_for(store)
    experiment = client.get_experiment_by_name("tuning")
    (study,) = client.search_runs([experiment.experiment_id], "tags.kind = 'study'")
    assert study.info.status == "KILLED"
    trials = client.search_runs([experiment.experiment_id], "tags.kind = 'trial'")
    assert "RUNNING" not in {r.info.status for r in trials}  # none left behind as running
