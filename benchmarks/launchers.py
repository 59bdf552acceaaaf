"""Two launchers against one launcher with two workers: the same grid, the same wall time?

Trains one small grid (``--cells`` cells of the smoke budget with ``--iterations`` iterations)
three ways, each in a fresh local store:

- ``one launcher, W workers``: ``platform sweep bench --workers W`` (W = ``--launchers``);
- ``L launchers, 1 worker each``: the same command with ``--workers 1`` started L times at once,
  as one would in L terminals (or on L hosts sharing an MLflow server);

and prints each wall time, their ratio, how many cells each launcher trained, and whether every
cell was trained exactly once. Run it on an otherwise idle machine.

    python benchmarks/launchers.py [--cells 8] [--iterations 12] [--launchers 2]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from mlflow.tracking import MlflowClient

GRID = """
budget = "smoke"
seeds = {seeds}
[overrides]
iterations = {iterations}
[grid]
task = ["edge"]
protocol = ["2d", "sensor"]
history = [2]
"""


def run_launchers(root: Path, launchers: int, workers: int, cells: int, iterations: int) -> dict:
    """Start ``launchers`` sweeps of ``workers`` workers at once on a fresh store under
    ``root``; their wall time (s), exit codes, cell runs per key and cells won per launcher."""
    (root / "experiments").mkdir(parents=True)
    (root / "experiments" / "bench.toml").write_text(
        GRID.format(seeds=cells // 2, iterations=iterations)
    )
    env = {
        **os.environ,
        "SWARMCOMM_RESULTS": str(root / "results"),
        "SWARMCOMM_EXPERIMENTS": str(root / "experiments"),
        "MLFLOW_DISABLE_TELEMETRY": "true",
    }
    command = [sys.executable, "-m", "swarmcomm.cli", "sweep", "bench", "--workers", str(workers)]
    start = time.perf_counter()
    processes = [
        subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for _ in range(launchers)
    ]
    codes = [p.wait() for p in processes]
    wall = time.perf_counter() - start
    client = MlflowClient(f"sqlite:///{root / 'results' / 'mlflow.db'}")
    sweeps = client.get_experiment_by_name("sweeps")
    runs = client.search_runs([sweeps.experiment_id], "tags.kind = 'cell'")
    claims = client.get_experiment_by_name("sweeps-claims")
    won = client.search_runs([claims.experiment_id], "tags.claim_won = 'true'")
    return {
        "wall_s": wall,
        "codes": codes,
        "runs_per_key": Counter(r.data.tags["run_key"] for r in runs),
        "finished": sum(r.info.status == "FINISHED" for r in runs),
        "cells_per_launcher": sorted(Counter(r.data.tags["launcher"] for r in won).values()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=8, help="cells in the grid (even)")
    parser.add_argument("--iterations", type=int, default=12, help="iterations per cell")
    parser.add_argument("--launchers", type=int, default=2)
    args = parser.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, launchers, workers in (
            (f"one launcher, {args.launchers} workers", 1, args.launchers),
            (f"{args.launchers} launchers, 1 worker each", args.launchers, 1),
        ):
            root = Path(tmp) / f"{launchers}x{workers}"
            result = run_launchers(root, launchers, workers, args.cells, args.iterations)
            results[name] = result
            once = set(result["runs_per_key"].values()) == {1}
            print(
                f"{name:28s} {result['wall_s']:7.1f} s  exit codes {result['codes']}  "
                f"{result['finished']} of {args.cells} cells finished, each trained once: {once}; "
                f"cells per launcher {result['cells_per_launcher']}"
            )
    one, many = (r["wall_s"] for r in results.values())
    print(f"wall time, {args.launchers} launchers / one launcher: {many / one:.2f}")


if __name__ == "__main__":
    main()
