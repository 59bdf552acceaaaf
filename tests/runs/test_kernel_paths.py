"""Kernel paths (`TrainConfig.kernel_paths`): a run of ``narrow`` trains in a process started
with the narrowest CPU kernels, whoever starts it (a sweep's local workers, a Ray task,
``platform train``, its resumption), and no process trains a run of other kernel paths than its
own. Real worker processes, a real local Ray, a real sqlite store."""

import os
import subprocess
import sys

import pytest
import torch

from helpers import client_for, kernel_paths_experiment
from swarmcomm.learn import TrainConfig, budget
from swarmcomm.learn.devices import (
    KernelPathError,
    process_kernel_paths,
    require_kernel_paths,
    set_kernel_paths,
)
from swarmcomm.runs import train as runs_train
from swarmcomm.runs.executors import LocalExecutor
from swarmcomm.runs.registry import load_sweep, run_key
from swarmcomm.runs.sweep import run_sweep

NARROW_TAG = "ATEN_CPU_CAPABILITY=default, MKL_CBWR=COMPATIBLE, NUMBA_CPU_NAME=generic"

KERNELS = kernel_paths_experiment(seeds=1)


def cell_tags_by_variant(store) -> dict[str, dict[str, str]]:
    client = client_for(store)
    experiment = client.get_experiment_by_name("sweeps").experiment_id
    runs = client.search_runs([experiment], "tags.kind = 'cell'")
    assert all(run.info.status == "FINISHED" for run in runs)
    return {run.data.tags["variant"]: run.data.tags for run in runs}


def assert_each_cell_trained_on_its_kernel_paths(store) -> None:
    tags = cell_tags_by_variant(store)
    assert tags["native"]["kernel_paths"] == "native"
    assert tags["native"]["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert tags["narrow"]["kernel_paths"] == NARROW_TAG
    assert tags["narrow"]["cpu_capability"] == "DEFAULT"  # torch's unvectorized kernels


def test_the_kernel_paths_are_part_of_a_runs_key_and_native_keeps_the_key_it_had():
    edge_h2 = {**budget("5M"), "task": "edge", "protocol": "2d", "history": 2}
    native, narrow = TrainConfig(**edge_h2), TrainConfig(**edge_h2, kernel_paths="narrow")
    assert run_key(native) == "fc64571bf1fa60b5"  # the archived edge-history/h2 seed 0's
    assert run_key(narrow) != run_key(native)
    with pytest.raises(ValueError, match="kernel_paths must be one of native, narrow"):
        TrainConfig(kernel_paths="avx")


def test_a_local_sweep_trains_each_cell_on_its_kernel_paths(store):
    (store / "experiments" / "kernels.toml").write_text(KERNELS)
    executor = LocalExecutor(2)
    try:
        assert run_sweep(load_sweep("kernels"), executor)["finished"] == 2
    finally:
        executor.shutdown()
    assert_each_cell_trained_on_its_kernel_paths(store)


def test_a_ray_sweep_trains_each_cell_on_its_kernel_paths(store, monkeypatch):
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")
    import ray

    from swarmcomm.cli import main

    (store / "experiments" / "kernels.toml").write_text(KERNELS)
    try:
        assert main(["sweep", "kernels", "--backend", "ray", "--workers", "2"]) == 0
    finally:
        if ray.is_initialized():
            ray.shutdown()
    assert_each_cell_trained_on_its_kernel_paths(store)


def test_platform_train_and_its_resumption_start_on_the_runs_kernel_paths(tmp_path):
    """The command starts itself again with the variables, from a process without them."""
    environment = {k: v for k, v in os.environ.items() if not k.startswith(("ATEN_", "MKL_C"))}
    uri = f"sqlite:///{tmp_path / 'results' / 'mlflow.db'}"
    (tmp_path / "results").mkdir()
    platform = [sys.executable, "-m", "swarmcomm.cli"]
    trained = subprocess.run(
        [
            *platform,
            "train",
            "--budget",
            "smoke",
            "--kernel-paths",
            "narrow",
            "--tracking-uri",
            uri,
        ],
        env=environment,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert trained.returncode == 0, trained.stderr
    run_id = trained.stdout.strip().splitlines()[-1]
    client = client_for(tmp_path)
    assert client.get_run(run_id).data.tags["cpu_capability"] == "DEFAULT"
    client.set_tag(run_id, "cpu_capability", "not recorded again")
    resumed = subprocess.run(
        [*platform, "train", "--resume", run_id, "--iterations", "3", "--tracking-uri", uri],
        env=environment,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    run = client.get_run(run_id)
    assert run.data.tags["cpu_capability"] == "DEFAULT"
    assert run.data.tags["kernel_paths"] == NARROW_TAG
    assert len(client.get_metric_history(run_id, "return_mean")) == 3


def test_no_process_trains_a_run_of_other_kernel_paths_than_its_own(tmp_path):
    assert process_kernel_paths() == "native"  # the tests run on the native kernels
    config = TrainConfig(**budget("smoke"), kernel_paths="narrow")
    (tmp_path / "results").mkdir()
    uri = f"sqlite:///{tmp_path / 'results' / 'mlflow.db'}"
    with pytest.raises(KernelPathError, match="ATEN_CPU_CAPABILITY=default MKL_CBWR=COMPATIBLE"):
        runs_train.train(config, uri)
    assert not client_for(tmp_path).search_runs(["0"])  # refused before any run is made
    require_kernel_paths("native")
    with pytest.raises(KernelPathError, match="has imported torch"):
        set_kernel_paths("narrow")  # torch has chosen its kernels in this process
    assert process_kernel_paths({"ATEN_CPU_CAPABILITY": "avx2"}) is None
