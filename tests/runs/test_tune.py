import os
import re
import signal
import subprocess
import sys

import optuna
import pytest
from mlflow.tracking import MlflowClient

from devtools import CHROMIUM, Browser
from helpers import SHUTDOWN_S, free_port, interruptible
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


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_a_study_opens_in_optuna_dashboard_in_a_real_browser(store):
    """``platform tune-dashboard STUDY``: optuna-dashboard on the study's storage, on loopback;
    headless Chromium shows the study's page with its name and trials."""
    storage = tune.open_storage(None)  # the default journal, as `platform tune` writes it
    study = optuna.create_study(study_name="edge-2d-h2-smoke", storage=storage)
    study.optimize(lambda trial: trial.suggest_float("max_kl", 1e-3, 5e-2), n_trials=3)
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "tune-dashboard", study.study_name]
        + ["--port", str(port)],
        env=os.environ,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        preexec_fn=interruptible,
    )
    browser = Browser()
    try:
        first = server.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/dashboard/studies/\d+", first)
        assert url, first
        seconds, page = browser.wait_for(url.group(0), "max_kl", deadline_s=120)
        assert page, f"the study's page did not show its parameter in 120 s: {first}"
        assert study.study_name in page
    finally:
        browser.close()
        os.killpg(server.pid, signal.SIGINT)
        server.wait(timeout=SHUTDOWN_S)


def test_tune_dashboard_names_a_missing_study(store, capsys):
    tune.tune("edge", "2d", 2, trials=1, budget_name="smoke")
    assert main(["tune-dashboard", "no-such-study"]) == 2
    err = capsys.readouterr().err
    assert "no study 'no-such-study'" in err and "edge-2d-h2-smoke" in err
