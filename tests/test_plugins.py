"""Extending swarmcomm from outside: an installed plugin package, a module an experiment file
imports, and a cell whose worker cannot build it (recorded with its reason)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from swarmcomm import plugins
from swarmcomm.cli import main
from swarmcomm.learn import TrainConfig
from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS
from swarmcomm.runs.executors import LocalExecutor
from swarmcomm.runs.registry import load_sweep
from swarmcomm.runs.sweep import cell_states, run_sweep
from swarmcomm.runs.tracking import load_checkpoint, open_store
from swarmcomm.sim.scene import Scene
from swarmcomm.tasks import TASKS, Metric, TaskBase, register_task

EXAMPLE = Path(__file__).parent / "plugins" / "swarmcomm-gather"
SWEEP_EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "tutorials" / "examples"


def test_the_installed_entry_points_are_read_once_per_process(monkeypatch):
    """Every configuration looks its task and protocol up. Reading the entry points scans
    every installed distribution, and doing so on each lookup made loading the experiment
    files (as the dashboard does on every page) take seconds."""
    reads = []
    read = plugins.entry_points
    monkeypatch.setattr(plugins, "entry_points", lambda **kw: reads.append(kw) or read(**kw))
    plugins._installed.cache_clear()
    for seed in range(20):
        TrainConfig(task="link", protocol="2dsp", seed=seed)
    load_sweep("paper")
    SCRIPTED_CONTROLLERS.lookup("chain")
    assert sorted(r["group"] for r in reads) == sorted(plugins.GROUPS)


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory) -> dict[str, str]:
    """The process environment of a user who pip-installed the example plugin."""
    site, source = tmp_path_factory.mktemp("site"), tmp_path_factory.mktemp("src") / "plugin"
    shutil.copytree(EXAMPLE, source)  # pip builds in the source tree: keep the repository clean
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", site, source],
        check=True,
    )
    env = dict(os.environ, MLFLOW_DISABLE_TELEMETRY="true")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(site), env.get("PYTHONPATH")) if p)
    return env


def platform(env: dict[str, str], *args: str, cwd: Path) -> subprocess.CompletedProcess:
    command = [sys.executable, "-c", "import sys; from swarmcomm.cli import main; sys.exit(main())"]
    return subprocess.run(
        [*command, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=600
    )


@pytest.mark.slow
def test_an_installed_plugin_is_listed_swept_in_fresh_workers_and_drawn(plugin_env, tmp_path):
    listing = platform(plugin_env, "list", cwd=tmp_path)
    assert listing.returncode == 0, listing.stderr
    assert "gather" in listing.stdout and "nearest" in listing.stdout
    assert "metric mean_distance" in listing.stdout
    assert "window-mlp" in listing.stdout

    uri = f"sqlite:///{tmp_path / 'store.db'}"
    sweep_file = str(EXAMPLE / "gather.toml")
    swept = platform(
        plugin_env, "sweep", sweep_file, "--workers", "2", "--tracking-uri", uri, cwd=tmp_path
    )
    assert swept.returncode == 0, swept.stdout + swept.stderr
    assert "2 finished, 0 failed of 2 cells" in swept.stdout
    networks = str(EXAMPLE / "networks.toml")
    swept = platform(plugin_env, "sweep", networks, "--tracking-uri", uri, cwd=tmp_path)
    assert "2 finished, 0 failed of 2 cells" in swept.stdout, swept.stdout + swept.stderr

    status = platform(plugin_env, "status", sweep_file, "--tracking-uri", uri, cwd=tmp_path)
    assert "finished 2" in status.stdout, status.stdout + status.stderr

    read = (
        "import sys; from swarmcomm.analysis import curve_metrics, metric_histories;"
        "from swarmcomm.runs.tracking import open_store; c = open_store(sys.argv[1]);"
        "exp = c.get_experiment_by_name('sweeps').experiment_id;"
        "runs = c.search_runs([exp], \"tags.kind = 'cell'\");"
        "h = metric_histories(c, [r.info.run_id for r in runs]);"
        "print(sorted(set(h.metric)), 'mean_distance' in curve_metrics())"
    )
    curves = subprocess.run(
        [sys.executable, "-c", read, uri], env=plugin_env, capture_output=True, text=True
    )
    assert "'mean_distance'" in curves.stdout and curves.stdout.strip().endswith("True"), curves

    gif = tmp_path / "gather.gif"
    demo = platform(
        plugin_env,
        "demo",
        "--task",
        "gather",
        "--steps",
        "5",
        "--every",
        "5",
        "--out",
        str(gif),
        cwd=tmp_path,
    )
    assert demo.returncode == 0, demo.stderr
    assert gif.stat().st_size > 0


@pytest.mark.slow
def test_an_experiment_file_imports_a_module_next_to_it_in_every_worker(tmp_path):
    for name in ("spread_task.py", "spread.toml"):  # the sweep tutorial's example
        shutil.copy(SWEEP_EXAMPLE / name, tmp_path / name)
    env = dict(os.environ, MLFLOW_DISABLE_TELEMETRY="true")
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    swept = platform(
        env,
        "sweep",
        str(tmp_path / "spread.toml"),
        "--workers",
        "1",
        "--tracking-uri",
        uri,
        cwd=tmp_path.parent,
    )
    assert swept.returncode == 0, swept.stdout + swept.stderr
    assert "4 finished, 0 failed of 4 cells" in swept.stdout


def test_a_network_of_ones_own_trains_by_autograd_from_an_experiment_file(tmp_path):
    """The example plugin's network module, named by an experiment file's ``imports``, with its
    own option: the sweep trains it in a fresh worker, and ``auto`` picks autograd for it."""
    shutil.copy(EXAMPLE / "swarmcomm_gather" / "window_mlp.py", tmp_path / "window_mlp.py")
    (tmp_path / "mlp.toml").write_text(
        'imports = ["window_mlp"]\nbudget = "smoke"\nseeds = 1\n[grid]\nnetwork = ["window-mlp"]\n'
        "[overrides]\nnetwork_options = { hidden = 16 }\n"
    )
    env = dict(os.environ, MLFLOW_DISABLE_TELEMETRY="true")
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    args = ["sweep", str(tmp_path / "mlp.toml"), "--workers", "1", "--tracking-uri", uri]
    swept = platform(env, *args, cwd=tmp_path.parent)
    assert swept.returncode == 0, swept.stdout + swept.stderr
    assert "1 finished, 0 failed of 1 cells" in swept.stdout
    client = open_store(uri)
    (run,) = client.search_runs(
        [client.get_experiment_by_name("sweeps").experiment_id], "tags.kind = 'cell'"
    )
    assert run.data.params["network"] == "window-mlp"
    assert run.data.params["network_options"] == "{'hidden': 16}"
    policy = load_checkpoint(client, run.info.run_id)["policy"]
    assert policy["net.layers.1.weight"].shape[0] == 16  # the option built the network
    assert run.data.params["update_backend_used"] == "autograd"
    assert "the network is a WindowMLP, not a HistoryNet" in run.data.tags["update_backend_reason"]


class OnlyInThisProcess(TaskBase):
    """A task registered in the test process only: fresh sweep workers do not know it."""

    name = "only-here"
    description = "registered by a test, never in a worker"
    metrics = (Metric("nothing", "always 0"),)

    def reward(self, scene: Scene, radius: float):
        zeros = scene.positions[..., 0].sum(axis=1) * 0.0
        return zeros, {"nothing": zeros}


@pytest.fixture
def task_only_here():
    register_task(OnlyInThisProcess)
    yield OnlyInThisProcess.name
    TASKS.unregister(OnlyInThisProcess.name)


def test_a_cell_failing_before_its_run_exists_is_recorded_with_its_reason(
    task_only_here, tmp_path, capsys
):
    path = tmp_path / "here.toml"
    path.write_text(
        f'budget = "smoke"\nseeds = 1\n[grid]\ntask = ["{task_only_here}"]\n'
        'protocol = ["2d"]\nhistory = [2]\n'
    )
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    sweep = load_sweep(str(path))
    executor = LocalExecutor(1)
    try:
        events = []
        counts = run_sweep(
            sweep, executor, uri, retries=1, report=lambda r: events.extend(r.events)
        )
    finally:
        executor.shutdown()
    assert counts["failed"] == 1
    assert any("failed: ValueError: unknown task 'only-here'" in e for e in events), events

    client = open_store(uri)
    state = cell_states(client, "sweeps", list(sweep.cells))[sweep.cells[0].key]
    assert state.status == "failed" and state.attempts == 2  # tried, then retried once
    assert "unknown task 'only-here'" in state.reason
    runs = client.search_runs(
        [client.get_experiment_by_name("sweeps").experiment_id], "tags.kind = 'cell'"
    )
    assert len(runs) == 2 and {r.info.status for r in runs} == {"FAILED"}

    assert main(["status", str(path), "--tracking-uri", uri]) == 0
    out = capsys.readouterr().out
    assert "failed 1" in out
    assert "why here/default seed 0 failed: ValueError: unknown task 'only-here'" in out


def test_a_scripted_controller_from_an_installed_package(tmp_path):
    """The ``swarmcomm.controllers`` entry-point group: a package's controller class is a
    ``--controller`` choice of ``platform evaluate`` and drives the robots."""
    site = tmp_path / "site"
    (site / "spin_plugin-0.1.dist-info").mkdir(parents=True)
    (site / "spin_plugin-0.1.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: spin-plugin\nVersion: 0.1\n"
    )
    (site / "spin_plugin-0.1.dist-info" / "entry_points.txt").write_text(
        "[swarmcomm.controllers]\nspin = spin_controller:Spin\n"
    )
    (site / "spin_controller.py").write_text(
        "import numpy as np\n\n"
        "class Spin:\n"
        "    task = 'edge'\n\n"
        "    def __init__(self, env):\n"
        "        self.shape = (env.n_envs, env.n_agents, 2)\n\n"
        "    def __call__(self, obs):\n"
        "        return np.tile(np.array([1.0, -1.0], dtype=np.float32), self.shape[:2] + (1,))\n"
    )
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])
    )
    args = [
        "evaluate",
        "--controller",
        "spin",
        "--task",
        "edge",
        "--agents",
        "4",
        "--episodes",
        "1",
    ]
    result = platform(env, *args, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    header, row = result.stdout.strip().splitlines()
    assert header.split()[:2] == ["agents", "return_mean"] and row.split()[0] == "4"
