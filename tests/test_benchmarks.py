"""The benchmarks' own instruments: what `benchmarks/train_iteration.py` reports of an update
(its matrix products' FLOPs) is counted on the update a run really takes, the fast path's."""

import importlib.util
from pathlib import Path

import torch

from swarmcomm.learn import TrainConfig, Trainer

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def benchmark_module(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_flop_count_runs_the_fast_path_and_counts_every_product():
    """Torch's own FLOP counter registers module hooks, under which the fast path refuses to
    run: the benchmark's count must take the update as it is, in-place products included."""
    flops_of = benchmark_module("train_iteration").MatrixFlops
    a, b = torch.randn(3, 4), torch.randn(4, 5)
    with flops_of() as counted:
        a @ b
        torch.zeros(3, 5).addmm_(a, b)
        torch.addmm(torch.zeros(5), a, b, out=torch.empty(3, 5))
    assert counted.total == 3 * (2 * 3 * 4 * 5)
    trainer = Trainer(
        TrainConfig(device="cpu", n_envs=2, episodes_per_iter=2, episode_steps=40, seed=0)
    )
    assert trainer.backend.name == "fast"
    rollouts = trainer.collect()
    with flops_of() as counted:
        trainer.update(rollouts)
    assert counted.total > 0
