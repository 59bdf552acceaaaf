"""Several `platform sweep` processes on one store: every cell trained exactly once.

Real launcher processes (each with its own worker pool) on a real sqlite store, and on a real
MLflow server on loopback.
"""

import os
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from helpers import TINY_GRID as GRID
from helpers import client_for, tracking_server
from swarmcomm.runs.claims import claims_experiment
from swarmcomm.runs.registry import load_sweep, unique_cells

ENV = {"MLFLOW_DISABLE_TELEMETRY": "true"}


def launch(name: str, *flags: str, tracking_uri: str | None = None) -> subprocess.Popen:
    """``platform sweep NAME --workers 1`` in a process (group) of its own."""
    command = [sys.executable, "-m", "swarmcomm.cli", "sweep", name, "--workers", "1", *flags]
    if tracking_uri:
        command += ["--tracking-uri", tracking_uri]
    return subprocess.Popen(
        command,
        env={**os.environ, **ENV},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def launch_together(names: list[str], apart_s: float, **kwargs) -> list[tuple[int, str]]:
    """Start one launcher per name, ``apart_s`` apart; (exit code, output) of each."""
    launchers = []
    for name in names:
        launchers.append(launch(name, **kwargs))
        time.sleep(apart_s)
    return [(p.wait(timeout=900), p.stdout.read()) for p in launchers]


def cell_runs(client: MlflowClient) -> list:
    experiment = client.get_experiment_by_name("sweeps")
    return client.search_runs([experiment.experiment_id], "tags.kind = 'cell'")


def keys_of(*names: str) -> set[str]:
    return {cell.key for name in names for cell in unique_cells(load_sweep(name))}


def trainers(client: MlflowClient, keys: set[str]) -> Counter:
    """Launcher -> how many of the cells ``keys`` it won (and so trained)."""
    experiment = client.get_experiment_by_name(claims_experiment("sweeps"))
    claims = client.search_runs([experiment.experiment_id], "tags.claim_won = 'true'")
    return Counter(r.data.tags["launcher"] for r in claims if r.data.tags["run_key"] in keys)


def assert_trained_once(client: MlflowClient, keys: set[str]) -> None:
    """Every cell has one run, FINISHED: none was trained twice, none was left behind."""
    runs = cell_runs(client)
    assert Counter(r.data.tags["run_key"] for r in runs) == Counter({key: 1 for key in keys})
    assert {r.info.status for r in runs} == {"FINISHED"}


def fill(store: Path) -> None:
    """An existing store: one earlier sweep's cells finished."""
    (store / "experiments" / "other.toml").write_text(GRID.replace('"2d", "sensor"', '"d", "b"'))
    result = launch("other").wait(timeout=900)
    assert result == 0


@pytest.mark.parametrize(
    "existing",
    [False, pytest.param(True, marks=pytest.mark.slow)],
    ids=["fresh-store", "existing-store"],
)
def test_three_launchers_of_one_grid_train_each_cell_once(store, existing):
    """The same command in three terminals, a second apart (fresh: none of them created the
    store before): all succeed, each cell is trained once, and the work is split."""
    (store / "experiments" / "grid.toml").write_text(GRID)
    if existing:
        fill(store)
    outcomes = launch_together(["grid"] * 3, apart_s=1.0)
    for code, output in outcomes:
        assert code == 0, output[-3000:]
        assert "Traceback" not in output, output[-3000:]
        assert "sweep grid: 4 finished, 0 failed of 4 cells" in output
    client = client_for(store)
    assert_trained_once(client, keys_of("grid") | (keys_of("other") if existing else set()))
    assert len(trainers(client, keys_of("grid"))) >= 2  # the launchers shared the grid
    # Whoever ran out of cells first waited for the others' last cells, and said for whom.
    waited = [re.search(r"is trained by \S+ pid \d+: waiting for it", out) for _, out in outcomes]
    assert any(waited), outcomes[0][1][-3000:]


@pytest.mark.slow
def test_overlapping_sweeps_train_their_shared_cell_once(store):
    """Two sweeps that share the cell 2d seed 0 (and 2d seed 1), launched together."""
    (store / "experiments" / "left.toml").write_text(GRID)
    (store / "experiments" / "right.toml").write_text(GRID.replace('"sensor"', '"1d"'))
    for code, output in launch_together(["left", "right"], apart_s=0.2):
        assert code == 0, output[-3000:]
    assert_trained_once(client_for(store), keys_of("left", "right"))


def test_a_launcher_killed_mid_cell_is_taken_over_by_the_other(store):
    """kill -9 of one launcher and its worker while its cell trains: the other launcher, on the
    same host, resumes that cell at once from its checkpoint and finishes the grid."""
    (store / "experiments" / "grid.toml").write_text(
        GRID.replace("history = [2]", "history = [2]\niterations = [8]\nepisode_steps = [300]")
    )
    victim = launch("grid")
    time.sleep(1.0)
    survivor = launch("grid")
    victims_run = _wait_for_a_run_past_iteration(store, victim, survivor, iteration=2)
    os.killpg(victim.pid, signal.SIGKILL)
    victim.wait()
    code = survivor.wait(timeout=900)
    output = survivor.stdout.read()
    assert code == 0, output[-3000:]
    client = client_for(store)
    assert_trained_once(client, keys_of("grid"))
    taken_over = client.get_run(victims_run)
    assert int(taken_over.data.tags["resumed_from_iteration"]) >= 1
    steps = [m.step for m in client.get_metric_history(victims_run, "return_mean")]
    assert sorted(steps) == list(range(1, 9))  # each iteration logged once


def _wait_for_a_run_past_iteration(
    store: Path, victim: subprocess.Popen, other: subprocess.Popen, iteration: int
) -> str:
    """The run id of a cell the victim launcher trains (its worker is in the victim's process
    group), once it is past ``iteration``."""
    deadline = time.time() + 300
    while time.time() < deadline:
        time.sleep(0.5)
        for launcher in (victim, other):
            assert launcher.poll() is None, launcher.stdout.read()[-3000:]
        try:
            runs = cell_runs(client_for(store))
        except Exception:  # noqa: BLE001 - the store may be mid-creation
            continue
        for run in runs:
            if (
                run.info.status == "RUNNING"
                and int(run.data.tags.get("iteration", 0)) >= iteration
                and _process_group(run.data.tags.get("worker_pid", "")) == victim.pid
            ):
                return run.info.run_id
    raise AssertionError(f"the victim launcher trained nothing past iteration {iteration}")


def _process_group(pid: str) -> int | None:
    try:
        return os.getpgid(int(pid))
    except (ValueError, ProcessLookupError):
        return None


@pytest.mark.slow
def test_three_launchers_on_a_tracking_server_train_each_cell_once(store, tmp_path):
    """The several-hosts way: launchers pointed at one MLflow server (here all on loopback)."""
    (store / "experiments" / "grid.toml").write_text(GRID)
    with tracking_server(tmp_path) as uri:
        outcomes = launch_together(["grid"] * 3, apart_s=1.0, tracking_uri=uri)
        for code, output in outcomes:
            assert code == 0, output[-3000:]
        client = MlflowClient(uri)
        assert_trained_once(client, keys_of("grid"))
        assert len(trainers(client, keys_of("grid"))) >= 2
