import pytest
from mlflow.tracking import MlflowClient

from swarmcomm.cli import main
from swarmcomm.runs import tune
from swarmcomm.runs.registry import load_sweep


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    return tmp_path


def test_tune_prunes_resumes_records_and_exports(store, monkeypatch):
    study = tune.tune("edge", "2d", 2, trials=4, budget_name="smoke")
    states = [t.state.name for t in study.trials]
    assert len(states) == 4 and "PRUNED" in states and "COMPLETE" in states
    again = tune.tune("edge", "2d", 2, trials=2, budget_name="smoke", workers=2)
    assert len(again.trials) == 6  # the same study, resumed from its journal
    proposals = [tuple(sorted(t.params.items())) for t in again.trials]
    assert len(set(proposals)) == 6  # no trial repeated: not by parallel workers, not on resume

    client = MlflowClient(tracking_uri=f"sqlite:///{store / 'results' / 'mlflow.db'}")
    experiment = client.get_experiment_by_name("tuning").experiment_id
    parents = client.search_runs([experiment], "tags.kind = 'study'")
    trials = client.search_runs([experiment], "tags.kind = 'trial'")
    assert len(parents) == 1 and len(trials) == 6
    assert {r.data.tags["mlflow.parentRunId"] for r in trials} == {parents[0].info.run_id}
    pruned = [r for r in trials if r.info.status == "KILLED"]
    assert pruned and all("pruned" in r.data.tags["stop_reason"] for r in pruned)

    exported = store / "experiments" / "tuned.toml"
    tune.export_best(again, exported, "edge", "2d", 2, "smoke")
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(store / "experiments"))
    sweep = load_sweep("tuned")
    assert len(sweep.cells) == 8
    assert sweep.cells[0].config.max_kl == again.best_trial.params["max_kl"]


def test_tune_rejects_bad_arguments(store, capsys):
    assert main(["tune", "edge", "--protocol", "2dsp", "--trials", "1", "--budget", "smoke"]) == 2
    assert "allowed tasks" in capsys.readouterr().err
