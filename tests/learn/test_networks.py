"""Every registered network trains in a sweep, each by the backend ``auto`` gives it."""

from swarmcomm.cli import main
from swarmcomm.learn.models import NETWORKS
from swarmcomm.runs.tracking import open_store


def test_the_networks_sweep_trains_every_built_in_network(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    args = ["sweep", "networks", "--budget", "smoke", "--seeds", "1", "--workers", "2"]
    assert main(args) == 0
    assert "3 finished, 0 failed of 3 cells" in capsys.readouterr().out
    client = open_store()
    runs = client.search_runs(
        [client.get_experiment_by_name("sweeps").experiment_id], "tags.kind = 'cell'"
    )
    used = {r.data.params["network"]: r.data.params["update_backend_used"] for r in runs}
    assert used == {"history": "fast", "history-relu": "autograd", "history-layernorm": "autograd"}
    assert set(used) <= set(NETWORKS)


def test_a_sweep_asking_fast_for_an_unsupported_network_stops_before_training(
    tmp_path, monkeypatch, capsys
):
    sweep = tmp_path / "fast-relu.toml"
    sweep.write_text(
        'budget = "smoke"\n[grid]\nnetwork = ["history", "history-relu"]\n'
        '[overrides]\nupdate_backend = "fast"\n'
    )
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    assert main(["sweep", str(sweep)]) == 2
    error = capsys.readouterr().err
    assert "history-relu" in error and "does not support network 'history-relu'" in error
    assert not (tmp_path / "results").exists()
