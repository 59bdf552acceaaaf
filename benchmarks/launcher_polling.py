"""What a sweep's launcher costs while its workers train: one poll of the store, and how often.

A launcher reads every cell's runs from the store at each poll (`cell_states`). This times that
read on a store (CPU seconds, the median of ``--polls``), and prints the share of a core the
launcher spends polling: with the wait it now takes between polls (`sweep.poll_interval`) and
with the fixed 2 s it used to wait.

    python benchmarks/launcher_polling.py [--sweep paper --budget paper --seeds 8]
        [--tracking-uri sqlite:///results/mlflow.db] [--polls 5]
"""

import argparse
import os
import statistics
import time

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

from swarmcomm.runs.cell_states import SWEEP_EXPERIMENT, cell_states  # noqa: E402
from swarmcomm.runs.registry import load_sweep  # noqa: E402
from swarmcomm.runs.sweep import POLL_S, poll_interval  # noqa: E402
from swarmcomm.runs.tracking import experiment_id, open_store, search_all  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default="paper")
    parser.add_argument("--budget", default=None)
    parser.add_argument("--seeds", type=int, default=None)
    parser.add_argument("--tracking-uri", default=None)
    parser.add_argument("--polls", type=int, default=5)
    args = parser.parse_args()
    client = open_store(args.tracking_uri)
    cells = load_sweep(args.sweep, args.seeds, args.budget).cells
    runs = len(search_all(client, [experiment_id(client, SWEEP_EXPERIMENT)], "tags.kind = 'cell'"))
    cell_states(client, SWEEP_EXPERIMENT, cells)  # warm: the first read opens the database
    costs = []
    for _ in range(args.polls):
        start = time.process_time()
        cell_states(client, SWEEP_EXPERIMENT, cells)
        costs.append(time.process_time() - start)
    cost = statistics.median(costs)
    interval = poll_interval(cost, staked=[])
    print(f"store: {runs} cell runs; sweep {args.sweep}: {len(cells)} cells")
    print(f"one poll: {cost:.3f} s of CPU (median of {args.polls})")
    print(f"polling every {interval:.1f} s (now): {100 * cost / interval:.1f} % of a core")
    print(f"polling every {POLL_S:.1f} s (before): {100 * cost / POLL_S:.1f} % of a core")


if __name__ == "__main__":
    main()
