"""Reading the store: a real MLflow sqlite store."""

import pandas as pd

from swarmcomm.analysis import HistoryCache
from swarmcomm.runs.tracking import experiment_id, open_store


def test_history_cache_reads_a_finished_run_once_and_a_running_one_each_time(tmp_path):
    client = open_store(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = experiment_id(client, "sweeps")
    done, running = (client.create_run(exp).info.run_id for _ in range(2))
    for step in (1, 2):
        client.log_metric(done, "return_mean", 10.0 * step, step=step)
        client.log_metric(running, "return_mean", float(step), step=step)
    client.set_terminated(done, "FINISHED")
    runs = pd.DataFrame({"run_id": [done, running], "status": ["FINISHED", "RUNNING"]})
    cache = HistoryCache(client, ("return_mean",))
    first = cache.histories(runs)
    assert sorted(first.groupby("run_id")["step"].max()) == [2, 2]

    client.log_metric(running, "return_mean", 3.0, step=3)  # the live run moves on
    client.log_metric(done, "return_mean", 99.0, step=3)  # (a finished run never does)
    second = cache.histories(runs)
    latest = second.groupby("run_id")["step"].max()
    assert latest[running] == 3  # read again
    assert latest[done] == 2  # served from the cache, not read again
    assert cache.histories(runs.iloc[:0]).empty


def test_the_sweep_tables_read_a_local_store_as_mlflows_search_does(tmp_path):
    """`cell_runs_by_key` reads a sqlite store by one query; a tracking server by MLflow's
    search. A cell trained twice (a failed try, then a finished run), a running cell, a run of
    another kind and a deleted run: both readings pick the same run for every key."""
    from swarmcomm.analysis.load import _cell_run, _sqlite_cell_runs, cell_runs_by_key
    from swarmcomm.runs.tracking import search_all

    client = open_store(f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = experiment_id(client, "sweeps")

    def cell(key: str, status: str, iteration: int, start: int, **metrics) -> str:
        tags = {"kind": "cell", "run_key": key, "iteration": str(iteration), "git_commit": "c0"}
        run_id = client.create_run(exp, start_time=start, tags=tags).info.run_id
        for name, value in metrics.items():
            client.log_metric(run_id, name, value, step=iteration)
        if status != "RUNNING":
            client.set_terminated(run_id, status)
        return run_id

    cell("a", "FAILED", 3, 1_000, return_mean=1.0)
    finished = cell("a", "FINISHED", 10, 2_000, return_mean=5.5)
    running = cell("b", "RUNNING", 4, 3_000)
    client.delete_run(cell("c", "FINISHED", 10, 4_000, return_mean=9.0))
    client.create_run(exp, tags={"kind": "sweep"})

    by_query = cell_runs_by_key(client)
    searched = [_cell_run(run) for run in search_all(client, [exp], "tags.kind = 'cell'")]
    assert sorted(_sqlite_cell_runs(client.tracking_uri, exp), key=str) == sorted(searched, key=str)
    assert set(by_query) == {"a", "b"}
    assert (by_query["a"].run_id, by_query["a"].return_mean, by_query["a"].iteration) == (
        finished,
        5.5,
        10,
    )
    assert (by_query["b"].run_id, by_query["b"].status, by_query["b"].return_mean) == (
        running,
        "RUNNING",
        None,
    )
