"""How long the dashboard takes to load a sweep of 100 runs x 500 iterations.

Fills a fresh local MLflow store with 100 synthetic cell runs (the metrics the dashboard plots,
500 iterations each), then times what a page does: find the sweep's runs, read their metric
histories, aggregate the curves over seeds.

    python benchmarks/dashboard_load.py [--runs 100] [--iterations 500]

With ``--store DIR`` it times the Sweeps page's reads on an existing results folder (say, one
filled by ``platform import results/reference``): the recorded invocations, the experiment
files, the cells' runs (by the local store's query, and by MLflow's search for comparison) and
every sweep's table, three times in one process as the dashboard's server reads them.

    python benchmarks/dashboard_load.py --store /tmp/reference
"""

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from mlflow.entities import Metric

from swarmcomm.analysis import learning_curves, metric_histories, sweep_runs
from swarmcomm.runs.cell_states import SWEEP_EXPERIMENT
from swarmcomm.runs.registry import load_sweep
from swarmcomm.runs.tracking import experiment_id, open_store

METRICS = ("return_mean", "env_steps", "edges", "too_close", "linked", "link_quality")


def fill(store: Path, runs: int, iterations: int) -> None:
    seeds = runs // 5
    (store / "experiments").mkdir(parents=True)
    (store / "experiments" / "bench.toml").write_text(
        f'budget = "quick"\nseeds = {seeds}\n[grid]\ntask = ["edge"]\n'
        'protocol = ["2d", "1d", "d", "b", "sensor"]\nhistory = [2]\n'
    )
    os.environ["SWARMCOMM_EXPERIMENTS"] = str(store / "experiments")
    client = open_store()
    exp = experiment_id(client, SWEEP_EXPERIMENT)
    rng = np.random.default_rng(0)
    for cell in load_sweep("bench").cells:
        run = client.create_run(exp, tags={"kind": "cell", "run_key": cell.key})
        now = int(time.time() * 1000)
        points = [
            Metric(name, float(rng.normal()), now, step)
            for step in range(1, iterations + 1)
            for name in METRICS
        ]
        for start in range(0, len(points), 1000):
            client.log_batch(run.info.run_id, metrics=points[start : start + 1000])
        client.set_terminated(run.info.run_id, "FINISHED")


def sweeps_page(store: Path) -> None:
    from swarmcomm.analysis import cell_runs_by_key, recorded_sweeps, runs_of
    from swarmcomm.analysis.load import _cell_run
    from swarmcomm.runs.registry import list_sweeps
    from swarmcomm.runs.tracking import search_all

    os.environ["SWARMCOMM_RESULTS"] = str(store)
    client = open_store()
    exp = client.get_experiment_by_name(SWEEP_EXPERIMENT).experiment_id
    for attempt in range(3):
        times = [time.perf_counter()]
        sweeps = [inv.sweep for inv in recorded_sweeps(client)]
        times.append(time.perf_counter())
        sweeps += [load_sweep(name) for name in list_sweeps()]
        times.append(time.perf_counter())
        by_key = cell_runs_by_key(client)
        times.append(time.perf_counter())
        for sweep in sweeps:
            runs_of(sweep, by_key)
        times.append(time.perf_counter())
        searched = [_cell_run(r) for r in search_all(client, [exp], "tags.kind = 'cell'")]
        search_s = time.perf_counter() - times[-1]
        parts = [b - a for a, b in zip(times, times[1:], strict=False)]
        print(
            f"Sweeps page {attempt + 1}: {times[-1] - times[0]:.2f} s (invocations {parts[0]:.2f} "
            f"s, experiment files {parts[1]:.2f} s, {len(by_key)} cells' runs {parts[2]:.2f} s "
            f"[MLflow's search of the {len(searched)} runs: {search_s:.2f} s], "
            f"{len(sweeps)} tables {parts[3]:.2f} s)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--iterations", type=int, default=500)
    parser.add_argument("--store", type=Path, help="time the Sweeps page on this results folder")
    args = parser.parse_args()
    if args.store:
        os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
        sweeps_page(args.store)
        return
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["SWARMCOMM_RESULTS"] = str(Path(tmp) / "results")
        os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
        start = time.perf_counter()
        fill(Path(tmp), args.runs, args.iterations)
        print(
            f"filled {args.runs} runs x {args.iterations} iterations x {len(METRICS)} metrics "
            f"in {time.perf_counter() - start:.1f} s"
        )
        client = open_store()
        sweep = load_sweep("bench")
        for attempt in range(3):
            start = time.perf_counter()
            runs = sweep_runs(client, sweep)
            found = time.perf_counter()
            histories = metric_histories(client, list(runs["run_id"]))
            read = time.perf_counter()
            curves = learning_curves(runs, histories)
            done = time.perf_counter()
            print(
                f"load {attempt + 1}: {done - start:.2f} s (runs {found - start:.2f} s, "
                f"histories {read - found:.2f} s for {len(histories):,} points, "
                f"curves {done - read:.2f} s, {len(curves):,} curve points)"
            )


if __name__ == "__main__":
    main()
