"""A remote store that is briefly away is waited for and said so; a wrong one fails in one line."""

import threading
import time

import pytest
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from clusters import mlflow_server
from helpers import free_port
from swarmcomm.cli import main
from swarmcomm.runs import patience
from swarmcomm.runs.liveness import HEARTBEAT_TAG, HOST_TAG, PID_TAG, holder_alive, stale_after_s
from swarmcomm.runs.patience import Outage, PatientClient, away_reason, check_reachable
from swarmcomm.runs.tracking import open_store


def test_a_call_waits_for_a_server_that_comes_back_and_says_so(tmp_path, capsys):
    """kill -9 of the tracking server, back 6 s later: a client's call returns once it is, and
    stderr says what it waited for and for how long."""
    backend = f"sqlite:///{tmp_path / 'server.db'}"
    with mlflow_server(backend, tmp_path / "server") as server:
        client = open_store(server.uri)  # MLflow's retries shortened, calls patient
        assert isinstance(client, PatientClient)
        experiment = client.create_experiment("kept")
        server.kill()
        threading.Timer(6.0, server.start).start()
        began = time.monotonic()
        assert client.get_experiment(experiment).name == "kept"
        assert time.monotonic() - began >= 5.0
    said = capsys.readouterr().err
    assert f"waiting for the tracking store {server.uri}: connection refused" in said
    assert f"the tracking store {server.uri} answers again, after" in said


def test_a_create_run_whose_answer_was_lost_makes_one_run(tmp_path, monkeypatch):
    """The store made the run but the answer never came: the retry finds that run instead of
    making a second."""
    client = PatientClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    experiment = client.create_experiment("cells")
    real_create = MlflowClient.create_run
    lost = []

    def answer_lost_once(self, *args, **kwargs):
        run = real_create(self, *args, **kwargs)
        if not lost:
            lost.append(run.info.run_id)
            raise MlflowException("API request failed: Read timed out. (read timeout=120)")
        return run

    monkeypatch.setattr(MlflowClient, "create_run", answer_lost_once)
    run = client.create_run(experiment, run_name="once", tags={"kind": "cell"})
    assert run.info.run_id == lost[0]
    assert len(client.search_runs([experiment])) == 1


def test_an_outage_does_not_make_live_holders_look_dead(monkeypatch):
    """Nobody could beat while the store was away: a holder on another host whose heartbeat is
    older than the timeout is alive while the store came back less than the timeout ago."""
    monkeypatch.setattr(patience, "_BACK_AT", 0.0)  # no outage in this process yet
    now = time.time()
    tags = {HOST_TAG: "elsewhere", PID_TAG: "1", HEARTBEAT_TAG: f"{now - 2 * stale_after_s()}"}
    assert not holder_alive(tags, 0, now)
    Outage("http://store:5000").ended()
    assert holder_alive(tags, 0, time.time())
    assert not holder_alive(tags, 0, time.time() + stale_after_s() + 1)


def test_what_counts_as_the_store_being_away():
    refused = "Max retries exceeded with url: /api (Caused by NewConnectionError(... refused'))"
    assert away_reason(MlflowException(refused.replace("refused'", "Connection refused'"))) == (
        "connection refused"
    )
    database = "INTERNAL_ERROR: (psycopg.OperationalError) server closed the connection"
    assert away_reason(MlflowException(database)) == "its database does not answer"
    assert away_reason(MlflowException("error code 503 != 200")) == "HTTP 503"
    assert away_reason(MlflowException("RESOURCE_DOES_NOT_EXIST: Run 'x' not found")) is None
    assert away_reason(KeyError("connection refused")) is None  # not the store's error


def test_an_unreachable_tracking_uri_fails_at_once_in_one_line(capsys):
    for uri, why in [
        (f"http://127.0.0.1:{free_port()}", "Connection refused"),
        (f"postgresql://someone@127.0.0.1:{free_port()}/mlflow", "Connection refused"),
        ("http://no-such-host.invalid:5000", "Name or service not known"),
    ]:
        assert main(["status", "smoke", "--tracking-uri", uri]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"platform status: error: tracking URI {uri} cannot be reached")
        assert why in err and "\n" not in err


def test_a_server_that_refuses_the_name_it_is_reached_by_is_said_so(tmp_path):
    """MLflow's server answers only to the names it allows (``platform ui --allowed-hosts``): a
    URI with another name fails in one line that says which flag lets it in."""
    backend = f"sqlite:///{tmp_path / 'server.db'}"
    allowed = ("--allowed-hosts", "localhost,localhost:*")
    with mlflow_server(backend, tmp_path / "server", flags=allowed) as server:
        check_reachable(f"http://localhost:{server.port}")
        with pytest.raises(ValueError, match=r"--allowed-hosts 127\.0\.0\.1,127\.0\.0\.1:\*"):
            check_reachable(f"http://127.0.0.1:{server.port}")
