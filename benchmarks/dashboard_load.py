"""How long the dashboard takes to load a sweep of 100 runs x 500 iterations.

Fills a fresh local MLflow store with 100 synthetic cell runs (the metrics the dashboard plots,
500 iterations each), then times what a page does: find the sweep's runs, read their metric
histories, aggregate the curves over seeds.

    python benchmarks/dashboard_load.py [--runs 100] [--iterations 500]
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--iterations", type=int, default=500)
    args = parser.parse_args()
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
