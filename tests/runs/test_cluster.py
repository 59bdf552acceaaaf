"""The several-hosts path as a lab runs it: a PostgreSQL server, an MLflow server on it, and
launchers on two hosts (network and UTS namespaces with their own hostnames and addresses), all
real processes; with faults: a host killed, the database restarted, the server down for 30 s.
"""

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import optuna
import pytest
from mlflow.tracking import MlflowClient

from clusters import Host, MlflowServer, hosts, mlflow_server, postgres_server
from helpers import TINY_GRID as GRID
from swarmcomm.cli import main
from swarmcomm.runs import tune
from swarmcomm.runs.claims import claims_experiment
from swarmcomm.runs.registry import load_sweep, unique_cells
from swarmcomm.runs.tune import aggregate

LONGER = GRID.replace("history = [2]", "history = [2]\niterations = [8]\nepisode_steps = [300]")
STALE_S = 20.0  # the hosts' heartbeat timeout (SWARMCOMM_STALE_AFTER_S), short for the tests


@pytest.fixture(scope="module")
def postgres():
    with postgres_server() as server:
        yield server


@pytest.fixture(scope="module")
def network():
    with hosts("alpha", "beta") as net:
        yield net


@pytest.fixture
def server(postgres, network, tmp_path):
    """An MLflow server on a database of its own, reached by the hosts at the gateway."""
    database = postgres.create_database()
    with mlflow_server(postgres.uri(database), tmp_path / "server", network.gateway) as served:
        yield served


def sweep_on(host: Host, name: str, uri: str, root: Path, *flags: str) -> subprocess.Popen:
    """The cluster guide's several-launchers command (docs/guides/cluster.md) on ``host``:
    ``platform sweep NAME --tracking-uri URI``, one worker; its output in ``ROOT/HOST.log``."""
    env = {
        **os.environ,
        "SWARMCOMM_RESULTS": str(root / host.name),  # each host its own disk
        "SWARMCOMM_STALE_AFTER_S": str(STALE_S),
        "MLFLOW_DISABLE_TELEMETRY": "true",
    }
    command = [sys.executable, "-m", "swarmcomm.cli", "sweep", name, "--tracking-uri", uri]
    log = (root / f"{host.name}.log").open("w")
    return host.popen([*command, "--workers", "1", *flags], env=env, stdout=log, stderr=log)


def output_of(host: Host, root: Path) -> str:
    return (root / f"{host.name}.log").read_text()


def cell_runs(client: MlflowClient) -> list:
    experiment = client.get_experiment_by_name("sweeps")  # None until a launcher made it
    if experiment is None:
        return []
    return client.search_runs([experiment.experiment_id], "tags.kind = 'cell'")


def assert_each_cell_once(client: MlflowClient, name: str) -> list:
    """Every cell of sweep ``name`` has exactly one run, FINISHED, each iteration logged once;
    no other cell runs (no FAILED records of a lost request, no doubles)."""
    keys = {cell.key for cell in unique_cells(load_sweep(name))}
    runs = cell_runs(client)
    assert Counter(r.data.tags["run_key"] for r in runs) == Counter({key: 1 for key in keys})
    assert {r.info.status for r in runs} == {"FINISHED"}
    for run in runs:
        steps = [m.step for m in client.get_metric_history(run.info.run_id, "return_mean")]
        iterations = int(run.data.params["iterations"])
        assert sorted(steps) == list(range(1, iterations + 1)), run.data.tags["run_key"]
    return runs


def wait_for_running_cell(client: MlflowClient, host: str, iteration: int, timeout_s: float = 300):
    """A cell run that ``host`` trains, once it is past ``iteration``."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        for run in cell_runs(client):
            tags = run.data.tags
            if (
                run.info.status == "RUNNING"
                and tags.get("worker_host") == host
                and int(tags.get("iteration", 0)) >= iteration
            ):
                return run
        time.sleep(0.5)
    raise AssertionError(f"{host} trained nothing past iteration {iteration}")


def test_launchers_on_two_hosts_split_the_grid(store, server, network):
    """The same command on two hosts against one PostgreSQL-backed server: both succeed, every
    cell is one FINISHED run, and each host trained some of them (by their hostnames)."""
    (store / "experiments" / "grid.toml").write_text(GRID)
    alpha, beta = network.hosts
    launchers = [sweep_on(alpha, "grid", server.uri, store)]
    time.sleep(1.0)
    launchers.append(sweep_on(beta, "grid", server.uri, store))
    for launcher, host in zip(launchers, network.hosts, strict=True):
        assert launcher.wait(timeout=900) == 0, output_of(host, store)[-3000:]
        assert "sweep grid: 4 finished, 0 failed of 4 cells" in output_of(host, store)
    runs = assert_each_cell_once(MlflowClient(server.uri), "grid")
    assert {r.data.tags["worker_host"] for r in runs} == {"alpha", "beta"}


@pytest.mark.slow
def test_a_killed_host_s_cell_is_taken_over_from_its_checkpoint(store, server, network):
    """kill -9 of one host's launcher and its worker mid-cell: the other host resumes that cell
    from its checkpoint once the killed one's heartbeat is `STALE_S` old, logs each iteration
    once, and finishes the grid."""
    (store / "experiments" / "grid.toml").write_text(LONGER)
    alpha, beta = network.hosts
    victim = sweep_on(alpha, "grid", server.uri, store)
    time.sleep(1.0)
    survivor = sweep_on(beta, "grid", server.uri, store)
    client = MlflowClient(server.uri)
    taken = wait_for_running_cell(client, "alpha", iteration=2)
    last_beat = float(client.get_run(taken.info.run_id).data.tags["heartbeat"])
    os.killpg(victim.pid, signal.SIGKILL)
    alpha.kill_all()  # its worker too, wherever its process group
    assert survivor.wait(timeout=900) == 0, output_of(beta, store)[-3000:]
    runs = assert_each_cell_once(client, "grid")
    resumed = next(r for r in runs if r.info.run_id == taken.info.run_id)
    assert resumed.data.tags["worker_host"] == "beta"
    assert int(resumed.data.tags["resumed_from_iteration"]) >= 1
    # When beta resumed it: its progress line's time, against the victim's last heartbeat.
    variant = resumed.data.tags["variant"]
    line = re.search(rf"(\d\d:\d\d:\d\d) grid/{variant} seed \d resumed", output_of(beta, store))
    assert line, output_of(beta, store)[-3000:]
    assert clock_to_epoch(line.group(1)) - last_beat <= STALE_S + 10  # + a poll, rounding


def clock_to_epoch(clock: str) -> float:
    """A progress line's ``HH:MM:SS`` of today, in seconds since the epoch."""
    return time.mktime(time.strptime(f"{time.strftime('%Y-%m-%d')} {clock}", "%Y-%m-%d %H:%M:%S"))


@pytest.mark.slow
def test_a_sweep_outlives_a_database_restart_and_a_server_outage(store, postgres, server, network):
    """PostgreSQL restarted mid-sweep, then the MLflow server killed for 30 s: both launchers
    finish, every cell is trained once and logged once, and their output says what they waited
    for and when it came back."""
    (store / "experiments" / "grid.toml").write_text(LONGER)
    alpha, beta = network.hosts
    launchers = [sweep_on(alpha, "grid", server.uri, store)]
    time.sleep(1.0)
    launchers.append(sweep_on(beta, "grid", server.uri, store))
    client = MlflowClient(server.uri)
    wait_for_running_cell(client, "alpha", iteration=1)
    postgres.restart(down_s=3.0)
    wait_for_running_cell(client, "beta", iteration=1)
    outage(server, down_s=30.0)
    for launcher, host in zip(launchers, network.hosts, strict=True):
        assert launcher.wait(timeout=900) == 0, output_of(host, store)[-3000:]
    assert_each_cell_once(client, "grid")
    said = output_of(alpha, store) + output_of(beta, store)
    assert "its database does not answer" in said, said[-3000:]
    assert re.search(r"waiting for the tracking store http://\S+: connection refused", said)
    assert "answers again" in said
    assert "Traceback" not in said, said[-3000:]
    claims = client.get_experiment_by_name(claims_experiment("sweeps"))
    won = client.search_runs([claims.experiment_id], "tags.claim_won = 'true'")
    assert len(won) == len({r.data.tags["run_key"] for r in won})  # no cell won twice


def outage(server: MlflowServer, down_s: float) -> None:
    server.kill()
    time.sleep(down_s)
    server.start()


def test_tuning_scores_several_seeds_per_trial_on_postgresql(postgres, store):
    """``platform tune --seeds-per-trial 3 --storage postgresql://...`` with two workers: every
    trial trains seeds 0-2 (one MLflow run each, tagged with the trial), reports the IQM of their
    current returns to the pruner, and scores the IQM of their final returns; no trial repeats."""
    storage = postgres.uri(postgres.create_database())
    argv = ["tune", "edge", "--protocol", "2d", "--budget", "smoke", "--trials", "4"]
    assert main([*argv, "--workers", "2", "--seeds-per-trial", "3", "--storage", storage]) == 0
    study = optuna.load_study(study_name="edge-2d-h2-smoke", storage=storage)
    assert len(study.trials) == 4
    assert len({tuple(sorted(t.params.items())) for t in study.trials}) == 4
    client = MlflowClient(f"sqlite:///{store / 'results' / 'mlflow.db'}")
    for trial in study.trials:
        runs = [client.get_run(run_id) for run_id in trial.user_attrs["mlflow_run_ids"]]
        assert [r.data.tags["trial_seed"] for r in runs] == ["0", "1", "2"]
        assert {r.data.tags["trial"] for r in runs} == {str(trial.number)}
        assert [r.data.params["seed"] for r in runs] == ["0", "1", "2"]
        first = [client.get_metric_history(r.info.run_id, "return_mean")[0].value for r in runs]
        assert trial.intermediate_values[1] == pytest.approx(aggregate(first))
        if trial.state.name == "COMPLETE":
            assert trial.value == pytest.approx(aggregate(trial.user_attrs["seed_scores"]))
            assert {r.info.status for r in runs} == {"FINISHED"}
        else:  # pruned: all of its seeds stopped together
            assert {r.info.status for r in runs} == {"KILLED"}
    with pytest.raises(ValueError, match="scores 3 seed"):  # a study keeps its number of seeds
        tune.tune("edge", "2d", 2, trials=1, storage=storage, budget_name="smoke")


def test_the_score_of_several_seeds_is_their_interquartile_mean():
    assert aggregate([1.0, 2.0, 3.0, 100.0]) == 2.5  # the middle half
    assert aggregate([1.0, 2.0]) == 1.5  # too few to trim: the mean


@pytest.mark.slow
def test_a_ray_cluster_on_two_hosts_finishes_the_grid_on_the_server(store, server, network):
    """One Ray head (alpha), one worker node (beta), one CPU each: ``platform sweep --backend ray
    --ray-address`` from alpha trains every cell once, on both nodes, recorded on the server."""
    alpha, beta = network.hosts
    ray = shutil.which("ray", path=str(Path(sys.executable).parent)) or "ray"
    env = {**os.environ, "RAY_AUTH_MODE": "disabled", "RAY_USAGE_STATS_ENABLED": "0"}
    node = ["--num-cpus", "1", "--disable-usage-stats"]
    temp = {host.name: tempfile.mkdtemp(prefix=f"ray-{host.name}-") for host in network.hosts}
    head = f"{alpha.address}:6379"
    try:
        for host, role in [
            (alpha, ["--head", "--port", "6379", "--include-dashboard=false"]),
            (beta, ["--address", head]),
        ]:
            command = [ray, "start", *role, "--node-ip-address", host.address, *node]
            command += ["--temp-dir", temp[host.name]]
            started = subprocess.run(
                host.command(command), env=env, capture_output=True, text=True, timeout=300
            )
            assert started.returncode == 0, started.stderr[-3000:]
        (store / "experiments" / "grid.toml").write_text(GRID)
        ray_flags = ["--backend", "ray", "--ray-address", head, "--workers", "2"]
        launcher = sweep_on(alpha, "grid", server.uri, store, *ray_flags)
        assert launcher.wait(timeout=900) == 0, output_of(alpha, store)[-3000:]
        runs = assert_each_cell_once(MlflowClient(server.uri), "grid")
        assert {r.data.tags["worker_host"] for r in runs} == {"alpha", "beta"}
    finally:
        for host in network.hosts:
            host.kill_all()  # the Ray daemons of its node
            shutil.rmtree(temp[host.name], ignore_errors=True)
