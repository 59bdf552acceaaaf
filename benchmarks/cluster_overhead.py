"""The several-hosts path's cost: one grid on a PostgreSQL-backed MLflow server, by 1 and by 2
launchers; wall time, and what the claims and bookkeeping cost each cell.

Starts its own PostgreSQL server and MLflow server (``platform ui --tracking-uri
postgresql://...``, as docs/guides/cluster.md does), then trains ``--cells`` cells (the smoke
budget with ``--iterations`` iterations of ``--episode-steps`` steps) with one launcher of one
worker, and again in a fresh database with two launchers of one worker each. Per cell:

- **claim**: from the launcher's claim on the cell (the claim run's start) to the cell's run
  starting (stake, second read, win, the worker started and the run recorded);
- **release**: from the cell's run ending to its claim's release;
- **cell**: the cell run's own time (training, its per-iteration metrics and checkpoints).

and the overhead share (claim + release) / (claim + cell + release), over the cells after each
launcher's first (whose claim time is mostly its worker process starting: reported apart).
Prints medians and the largest share. Needs PostgreSQL's binaries (Debian: ``apt-get install
postgresql``); run on an otherwise idle machine.

    python benchmarks/cluster_overhead.py [--cells 4] [--iterations 30] [--episode-steps 500]
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mlflow.tracking import MlflowClient

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from clusters import mlflow_server, postgres_server  # noqa: E402

GRID = """
budget = "smoke"
seeds = {seeds}
[overrides]
iterations = {iterations}
episode_steps = {steps}
[grid]
task = ["edge"]
protocol = ["2d", "sensor"]
history = [2]
"""


def run_grid(uri: str, root: Path, launchers: int) -> float:
    """``launchers`` sweeps of one worker each, started together on the server ``uri``; their
    wall time (s)."""
    env = {
        **os.environ,
        "SWARMCOMM_EXPERIMENTS": str(root / "experiments"),
        "MLFLOW_DISABLE_TELEMETRY": "true",
    }
    command = [sys.executable, "-m", "swarmcomm.cli", "sweep", "bench", "--workers", "1"]
    command += ["--tracking-uri", uri]
    start = time.perf_counter()
    processes = []
    for i in range(launchers):
        processes.append(
            subprocess.Popen(
                command,
                env={**env, "SWARMCOMM_RESULTS": str(root / f"launcher-{i}")},
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
    codes = [p.wait() for p in processes]
    if any(codes):
        raise SystemExit(f"a launcher failed: exit codes {codes}")
    return time.perf_counter() - start


def cell_costs(client: MlflowClient) -> list[dict]:
    """Per cell: the claim, release and cell times (s), from the runs' start and end times."""
    cells = client.search_runs(
        [client.get_experiment_by_name("sweeps").experiment_id], "tags.kind = 'cell'"
    )
    claims_exp = client.get_experiment_by_name("sweeps-claims").experiment_id
    won = client.search_runs([claims_exp], "tags.claim_won = 'true'")
    claim_of = {r.data.tags["run_key"]: r for r in won}
    first_claim: dict[str, int] = {}
    for claim in won:
        launcher = claim.data.tags["launcher"]
        first_claim[launcher] = min(
            first_claim.get(launcher, claim.info.start_time), claim.info.start_time
        )
    rows = []
    for run in cells:
        claim = claim_of[run.data.tags["run_key"]]
        rows.append(
            {
                "claim_s": (run.info.start_time - claim.info.start_time) / 1000,
                "release_s": (claim.info.end_time - run.info.end_time) / 1000,
                "cell_s": (run.info.end_time - run.info.start_time) / 1000,
                # a launcher's first cell waits for its worker process to start (torch imports)
                "first": claim.info.start_time == first_claim[claim.data.tags["launcher"]],
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=4, help="cells in the grid (even)")
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--episode-steps", type=int, default=500)
    parser.add_argument("--verbose", action="store_true", help="print every cell's times")
    args = parser.parse_args()
    grid = GRID.format(seeds=args.cells // 2, iterations=args.iterations, steps=args.episode_steps)
    with tempfile.TemporaryDirectory() as tmp, postgres_server() as postgres:
        walls = {}
        for launchers in (1, 2):
            root = Path(tmp) / f"launchers-{launchers}"
            (root / "experiments").mkdir(parents=True)
            (root / "experiments" / "bench.toml").write_text(grid)
            database = postgres.uri(postgres.create_database())
            with mlflow_server(database, root / "server") as server:
                walls[launchers] = run_grid(server.uri, root, launchers)
                rows = cell_costs(MlflowClient(server.uri))
            later = [r for r in rows if not r["first"]]
            shares = [
                (r["claim_s"] + r["release_s"]) / (r["claim_s"] + r["cell_s"] + r["release_s"])
                for r in later
            ]
            median = {key: statistics.median(r[key] for r in later) for key in later[0]}
            starts = [r["claim_s"] for r in rows if r["first"]]
            print(
                f"{launchers} launcher(s): {walls[launchers]:6.1f} s wall for {len(rows)} cells; "
                f"a launcher's first cell: {statistics.median(starts):.1f} s from claim to run "
                f"(its worker starting); later cells (median): claim {median['claim_s']:.2f} s, "
                f"release {median['release_s']:.2f} s, cell {median['cell_s']:.1f} s; overhead "
                f"{100 * statistics.median(shares):.2f} % (median), {100 * max(shares):.2f} % (max)"
            )
            if args.verbose:
                for row in sorted(rows, key=lambda r: r["claim_s"]):
                    print("   ", ", ".join(f"{k} {v:.2f}" for k, v in row.items()))
        print(f"wall time, 2 launchers / 1 launcher: {walls[2] / walls[1]:.2f}")


if __name__ == "__main__":
    main()
