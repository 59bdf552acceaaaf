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
