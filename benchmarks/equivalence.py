"""Does a code change alter what is learnt? One sweep's cells in two stores, trained by the old
code and by the new: each arm's final returns side by side, their difference with a bootstrap
95 % CI, and whether it lies within the report's 10 % equivalence margin.

    # the old arm: the paper grid's archived runs (or a sweep run at the old commit)
    SWARMCOMM_RESULTS=old-store platform import results/reference
    # the new arm: the same cells, trained by this tree into a fresh store
    SWARMCOMM_RESULTS=new-store platform sweep speed-equivalence
    python benchmarks/equivalence.py old-store/mlflow.db new-store/mlflow.db [--sweep NAME]
        [--old-seeds 8]

A cell's run key is a hash of its config, not of the code, so both stores hold runs under the
same keys. Final return: the mean of a run's last 10 iterations (as in REPRODUCTION.md).
"Equivalent": the CI of new - old lies within +-10 % of the old mean; "within the margin": the
difference of the means does (with 3 seeds the CI is wide). Two trainings of one seed by
code that rounds differently are two independent samples of the cell after a few iterations, so
``--old-seeds N`` compares the new runs with all of the old store's first N seeds of each cell
(e.g. the paper grid's 8), unpaired, instead of with the old runs of the same seeds.
"""

import argparse
import os
from pathlib import Path

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

from swarmcomm.analysis.claims import MARGIN  # noqa: E402
from swarmcomm.analysis.load import metric_histories, sweep_runs  # noqa: E402
from swarmcomm.analysis.stats import compare, final_values  # noqa: E402
from swarmcomm.runs.registry import load_sweep  # noqa: E402
from swarmcomm.runs.tracking import open_store  # noqa: E402


def finals(database: Path, sweep_name: str, seeds: int | None = None):
    """Per cell of the sweep (at ``seeds`` seeds, default the file's) found finished in the
    store: its final return (``value``)."""
    client = open_store(f"sqlite:///{database.resolve()}")
    runs = sweep_runs(client, load_sweep(sweep_name, seeds=seeds))
    runs = runs[runs.status == "FINISHED"]
    histories = metric_histories(client, list(runs.run_id), ("return_mean",))
    return final_values(runs, histories)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="the old code's store (mlflow.db)")
    parser.add_argument("new", type=Path, help="the new code's store (mlflow.db)")
    parser.add_argument("--sweep", default="speed-equivalence")
    parser.add_argument(
        "--old-seeds", type=int, help="compare with the old store's first N seeds, unpaired"
    )
    args = parser.parse_args()
    paired = args.old_seeds is None
    old, new = finals(args.old, args.sweep, args.old_seeds), finals(args.new, args.sweep)
    print(f"final return (mean of the last 10 iterations), sweep {args.sweep}")
    print(
        f"{'arm':12s} {'seeds':>5s} {'old mean ± std':>18s} {'new mean ± std':>18s} "
        f"{'new - old [95 % CI]':>28s} {'margin':>8s}  verdict"
    )
    for variant in old.variant.unique():
        a = new[new.variant == variant].sort_values("seed")
        b = old[old.variant == variant]
        if paired:  # the seeds both stores have finished
            b = b[b.seed.isin(a.seed)]
            a = a[a.seed.isin(b.seed)]
        b = b.sort_values("seed")
        if a.empty:
            print(f"{variant:12s} no finished runs in the new store")
            continue
        c = compare(a.value.to_numpy(), b.value.to_numpy())
        margin = MARGIN * abs(b.value.mean())
        if -margin <= c["ci_low"] and c["ci_high"] <= margin:
            verdict = "equivalent"
        elif abs(c["difference"]) <= margin:
            verdict = "within the margin (CI wider)"
        else:
            verdict = "different"
        print(
            f"{variant:12s} {len(a):5d} {b.value.mean():9.1f} ± {b.value.std(ddof=0):6.1f} "
            f"{a.value.mean():9.1f} ± {a.value.std(ddof=0):6.1f} "
            f"{c['difference']:9.1f} [{c['ci_low']:7.1f}, {c['ci_high']:7.1f}] "
            f"{margin:8.1f}  {verdict}"
        )
        if not paired:
            for label, runs in (("old", b), ("new", a)):
                values = ", ".join(f"{v:.1f}" for v in runs.value)
                print(f"{'':12s} {label} seeds {list(runs.seed)}: {values}")
            continue
        for (_, x), (_, y) in zip(b.iterrows(), a.iterrows(), strict=True):
            print(f"{'':12s} seed {x.seed}: old {x.value:9.1f}   new {y.value:9.1f}")


if __name__ == "__main__":
    main()
