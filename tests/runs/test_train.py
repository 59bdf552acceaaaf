import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from mlflow.tracking import MlflowClient

from swarmcomm.cli import main
from swarmcomm.env import make_env
from swarmcomm.learn import TrainConfig, Trainer
from swarmcomm.learn.devices import PLACEMENT_FIELDS, describe_device, resolve_device
from swarmcomm.runs.train import UPDATE_PARAM, UPDATE_REASON_TAG

EVERY_METRIC = {
    "policy_std",
    "rewarded_fraction",
    "update_skipped",
    "return_mean",
    "return_std",
    "edges",
    "too_close",
    "kl",
    "entropy",
    "surrogate_gain",
    "line_search_steps",
    "step_accepted",
    "value_loss",
    "explained_variance",
    "env_steps",
    "agent_steps_per_s",
    "time_collect_s",
    "time_update_s",
}
TIMING = {"agent_steps_per_s", "time_collect_s", "time_update_s"}


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    return tmp_path / "results"


def client_for(store: Path) -> MlflowClient:
    return MlflowClient(tracking_uri=f"sqlite:///{(store / 'mlflow.db').resolve()}")


def train_smoke(capsys, *extra: str) -> str:
    args = [
        "train",
        "--budget",
        "smoke",
        "--task",
        "edge",
        "--protocol",
        "2d",
        "--history",
        "2",
        "--seed",
        "0",
        *extra,
    ]
    assert main(args) == 0
    return capsys.readouterr().out.strip().splitlines()[-1]


def test_train_smoke_writes_a_complete_mlflow_run(store, capsys):
    run_id = train_smoke(capsys)
    client = client_for(store)
    run = client.get_run(run_id)
    assert run.info.status == "FINISHED"
    assert set(run.data.metrics) >= EVERY_METRIC
    assert [m.step for m in client.get_metric_history(run_id, "return_mean")] == [1, 2]
    config = TrainConfig().to_dict()
    # where: tags, not params; what trained the update: a param of its own
    assert set(run.data.params) == set(config) - set(PLACEMENT_FIELDS) | {UPDATE_PARAM}
    assert run.data.params["max_kl"] == "0.01"
    assert run.data.params[UPDATE_PARAM] == "fast"  # the paper's network, auto
    assert run.data.tags[UPDATE_REASON_TAG] == "fast, as the networks are supported"
    for tag in ("task", "protocol", "history", "seed", "git_commit", "swarmcomm_version"):
        assert tag in run.data.tags
    assert run.data.tags["device"] == describe_device(resolve_device("auto"))
    assert run.data.tags["rollout_device"] == "cpu"
    # what its floats depend on beyond code and config: the CPU and its kernels' paths
    assert run.data.tags["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert run.data.tags["kernel_paths"] == "native" and run.data.tags["cpu"]
    artifacts = {a.path for a in client.list_artifacts(run_id)}
    assert {"config.json", "curve.csv", "checkpoints"} <= artifacts
    checkpoints = {a.path for a in client.list_artifacts(run_id, "checkpoints")}
    assert {"checkpoints/last.pt", "checkpoints/iter_00002.pt"} <= checkpoints
    # MLflow's browser opens a model-training experiment on its runs table.
    experiment = client.get_experiment(run.info.experiment_id)
    assert experiment.tags["mlflow.experimentKind"] == "custom_model_development"


def test_resume_continues_the_same_run(store, capsys):
    run_id = train_smoke(capsys)
    assert main(["train", "--resume", run_id, "--iterations", "4"]) == 0
    client = client_for(store)
    history = client.get_metric_history(run_id, "return_mean")
    assert [m.step for m in history] == [1, 2, 3, 4]
    assert client.get_run(run_id).info.status == "FINISHED"
    assert len(client.search_runs([client.get_run(run_id).info.experiment_id])) == 1


def test_iterations_logged_after_the_last_checkpoint_are_not_logged_twice(store, capsys):
    """A worker killed after logging iteration 3 but before its checkpoint: the resumed run
    trains iteration 3 again from checkpoint 2, and the store keeps one point per iteration."""
    run_id = train_smoke(capsys)  # checkpoint at iteration 2
    client = client_for(store)
    client.log_metric(run_id, "return_mean", -123.0, step=3)  # what the killed worker logged
    assert main(["train", "--resume", run_id, "--iterations", "4"]) == 0
    history = client.get_metric_history(run_id, "return_mean")
    assert sorted(m.step for m in history) == [1, 2, 3, 4]
    assert next(m.value for m in history if m.step == 3) == -123.0


def test_evaluate_runs_other_swarm_sizes_and_logs_them(store, capsys):
    run_id = train_smoke(capsys)
    assert main(["evaluate", run_id, "--agents", "5,20", "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "return_mean" in out and "edges" in out
    client = client_for(store)
    metrics = client.get_run(run_id).data.metrics
    assert {"eval_return_mean_n5", "eval_return_mean_n20", "eval_edges_n20"} <= set(metrics)
    path = client.download_artifacts(run_id, "evaluation.json", str(store))
    assert [row["agents"] for row in json.loads(Path(path).read_text())["rows"]] == [5, 20]


def test_same_config_and_seed_give_identical_metrics():
    config = TrainConfig(n_envs=2, episodes_per_iter=2, episode_steps=40, iterations=2)

    def metrics():
        trainer = Trainer(config)
        return [trainer.iterate() for _ in range(2)]

    first, second = metrics(), metrics()
    for a, b in zip(first, second, strict=True):
        for name in set(a) - TIMING:
            assert a[name] == b[name] or (math.isnan(a[name]) and math.isnan(b[name])), name


def test_bad_train_arguments_exit_2(store, capsys):
    assert main(["train", "--task", "edge", "--protocol", "2dsp", "--budget", "smoke"]) == 2
    assert "allowed tasks" in capsys.readouterr().err
    assert main(["train", "--budget", "smoke", "--n-envs", "3", "--episodes-per-iter", "4"]) == 2
    assert main(["train", "--resume", "0123456789abcdef0123456789abcdef"]) == 2


def random_policy_return(episodes: int = 8) -> float:
    env = make_env("edge", "2d", history=2, n_envs=episodes, seed=99)
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(500):
        _, _, done, info = env.step(rng.uniform(-1, 1, size=(episodes, 10, 2)))
    return float(info["episode"]["return"].mean())


@pytest.mark.slow
def test_short_training_on_the_edge_task_beats_a_random_policy():
    trainer = Trainer(TrainConfig(n_envs=8, episodes_per_iter=8, iterations=8))
    returns = [trainer.iterate()["return_mean"] for _ in range(8)]
    baseline = random_policy_return()
    assert np.mean(returns[-2:]) > baseline + 200, (returns, baseline)


def test_a_run_records_the_kernel_paths_forced_narrower(monkeypatch):
    from swarmcomm.learn.devices import cpu_tags

    monkeypatch.setenv("ATEN_CPU_CAPABILITY", "default")
    monkeypatch.setenv("NUMBA_CPU_NAME", "generic")
    monkeypatch.delenv("MKL_ENABLE_INSTRUCTIONS", raising=False)
    assert cpu_tags()["kernel_paths"] == "ATEN_CPU_CAPABILITY=default, NUMBA_CPU_NAME=generic"
