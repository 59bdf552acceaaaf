"""Claims on cells, step by step, on a real sqlite store (several launchers in one process)."""

import subprocess
import sys
import time

import pytest

from swarmcomm.runs.claims import LAUNCHER_TAG, OUTCOME_TAG, Claims
from swarmcomm.runs.liveness import HEARTBEAT_TAG, HOST_TAG, PID_TAG, STALE_AFTER_S, holder_tags
from swarmcomm.runs.tracking import open_store

KEY = "0123456789abcdef"


@pytest.fixture
def client(store):
    return open_store()


def launchers(client, n: int) -> list[Claims]:
    return [Claims(client, "sweeps") for _ in range(n)]


def test_a_lone_claim_wins(client):
    (a,) = launchers(client, 1)
    a.stake(KEY, "cell")
    assert a.settle(KEY) == "won"
    assert a.others(a.live()) == {}


def test_of_two_claims_staked_together_the_older_wins_whichever_reads_first(client):
    a, b = launchers(client, 2)
    a.stake(KEY, "cell")
    time.sleep(0.01)  # distinct start times
    b.stake(KEY, "cell")
    assert a.settle(KEY) == "waiting"  # not alone, but the older: it keeps its claim
    assert b.settle(KEY) == "withdrawn"
    assert a.settle(KEY) == "won"
    assert client.get_run(claim_id_of(client, b)).info.status == "KILLED"


def claim_id_of(client, claims: Claims) -> str:
    """The (ended) claim run of ``claims``'s launcher."""
    experiment = client.get_experiment_by_name("sweeps-claims")
    (run,) = client.search_runs(
        [experiment.experiment_id], f"tags.launcher = '{claims.launcher}'", run_view_type=3
    )
    return run.info.run_id


def test_a_claim_staked_after_a_win_withdraws_even_when_older_by_its_clock(client):
    a, b = launchers(client, 2)
    a.stake(KEY, "cell")
    assert a.settle(KEY) == "won"
    # b stakes now, on a host whose clock runs a minute behind: its claim looks the older.
    won_at = client.get_run(a.held[KEY]).info.start_time
    tags = {"kind": "claim", "run_key": KEY, LAUNCHER_TAG: b.launcher, **holder_tags()}
    b.held[KEY] = client.create_run(b.exp_id, start_time=won_at - 60_000, tags=tags).info.run_id
    assert b.settle(KEY) == "withdrawn"  # a won claim always wins
    assert b.others(b.live())[KEY].launcher == a.launcher


def test_a_released_claim_frees_the_cell(client):
    a, b = launchers(client, 2)
    a.stake(KEY, "cell")
    assert a.settle(KEY) == "won"
    a.release(KEY)
    assert client.get_run(claim_id_of(client, a)).data.tags[OUTCOME_TAG] == "released"
    b.stake(KEY, "cell")
    assert b.settle(KEY) == "won"


def dead_pid() -> int:
    """The id of a process of this host that has exited."""
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_the_claim_of_a_dead_process_on_this_host_is_taken_over_at_once(client):
    a, b = launchers(client, 2)
    a.stake(KEY, "cell")
    assert a.settle(KEY) == "won"
    client.set_tag(a.held[KEY], PID_TAG, str(dead_pid()))  # a's launcher was killed -9
    b.stake(KEY, "cell")
    assert b.settle(KEY) == "won"
    ended = client.get_run(a.held[KEY])
    assert ended.info.status == "KILLED" and ended.data.tags[OUTCOME_TAG] == "dead"


@pytest.mark.parametrize("silent_s", [10.0, STALE_AFTER_S + 10.0], ids=["fresh", "stale"])
def test_the_claim_of_another_host_is_taken_over_only_after_its_heartbeat_goes_stale(
    client, silent_s
):
    a, b = launchers(client, 2)
    a.stake(KEY, "cell")
    assert a.settle(KEY) == "won"
    client.set_tag(a.held[KEY], HOST_TAG, "another-host")
    client.set_tag(a.held[KEY], HEARTBEAT_TAG, f"{time.time() - silent_s:.3f}")
    b.stake(KEY, "cell")
    assert b.settle(KEY) == ("withdrawn" if silent_s < STALE_AFTER_S else "won")


def test_a_launcher_refreshes_the_heartbeat_of_its_claims(client):
    (a,) = launchers(client, 1)
    a.stake(KEY, "cell")
    before = float(client.get_run(a.held[KEY]).data.tags[HEARTBEAT_TAG])
    time.sleep(0.05)
    a.heartbeat(every_s=0.0)
    assert float(client.get_run(a.held[KEY]).data.tags[HEARTBEAT_TAG]) > before


def test_a_stopping_launcher_ends_every_claim_it_holds(client):
    a, b = launchers(client, 2)
    a.stake("k1", "one")
    assert a.settle("k1") == "won"
    a.stake("k2", "two")
    a.release_all()
    assert a.held == {}
    assert b.live() == {}
