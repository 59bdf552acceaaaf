"""A longer budget takes finished shorter runs on from their end, with a real sweep, real
worker processes and a real sqlite store."""

import torch

from helpers import client_for
from swarmcomm.cli import main
from swarmcomm.runs import train as runs_train
from swarmcomm.runs.cell_states import CONTINUED_FROM_TAG
from swarmcomm.runs.executors import LocalExecutor
from swarmcomm.runs.registry import load_sweep, unique_cells
from swarmcomm.runs.sweep import run_sweep
from swarmcomm.runs.tracking import load_checkpoint

SHORT = """
budget = "smoke"
seeds = 1
[overrides]
iterations = 2
[grid]
task = ["edge"]
protocol = ["2d"]
history = [2]
"""


def history(client, run_id: str, metric: str) -> list[tuple[int, float]]:
    return sorted((m.step, m.value) for m in client.get_metric_history(run_id, metric))


def test_a_longer_budget_continues_a_finished_run_to_what_training_from_scratch_gives(
    store, capsys
):
    (store / "experiments" / "short.toml").write_text(SHORT)
    (store / "experiments" / "long.toml").write_text(SHORT.replace("= 2\n[grid]", "= 4\n[grid]"))
    (short_cell,) = unique_cells(load_sweep("short"))
    (long_cell,) = unique_cells(load_sweep("long"))
    executor = LocalExecutor(1)
    try:
        run_sweep(load_sweep("short"), executor)
        capsys.readouterr()
        assert main(["sweep", "long", "--workers", "1"]) == 0
    finally:
        executor.shutdown()
    client = client_for(store)
    runs = client.search_runs([client.get_experiment_by_name("sweeps").experiment_id])
    by_key = {r.data.tags.get("run_key"): r for r in runs if r.data.tags.get("kind") == "cell"}
    short, long = by_key[short_cell.key], by_key[long_cell.key]
    assert long.info.status == "FINISHED"
    assert long.data.tags[CONTINUED_FROM_TAG] == short.info.run_id
    assert long.data.tags["resumed_from_iteration"] == "2"
    assert int(long.data.params["iterations"]) == 4
    said = f"long/default seed 0 continued from iteration 2 of run {short.info.run_id}"
    assert said in capsys.readouterr().out
    assert main(["status", "long"]) == 0
    assert f"{long.info.run_id}  (continued from {short.info.run_id})" in capsys.readouterr().out

    scratch = runs_train.train(long_cell.config, experiment="from-scratch")
    for metric in ("return_mean", "kl", "value_loss", "env_steps"):
        assert history(client, long.info.run_id, metric) == history(client, scratch, metric)
    continued = load_checkpoint(client, long.info.run_id)["policy"]
    trained = load_checkpoint(client, scratch)["policy"]
    assert all(torch.equal(continued[name], trained[name]) for name in trained)
    assert [s for s, _ in history(client, long.info.run_id, "return_mean")] == [1, 2, 3, 4]
