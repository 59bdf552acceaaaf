"""A baseline checkout against this tree, in one run: a benchmark script run with each tree's
package in turn, pair by pair, and the ratio (this tree / baseline) of each figure it reports.

    git worktree add ../baseline <commit>
    python benchmarks/versus.py ../baseline [--pairs 5] -- benchmarks/train_iteration.py --json

Two settings of one tree the same way: the baseline is this tree (``.``) and ``--this-args``
adds arguments to this side's runs only, e.g. the autograd update against the fast one::

    python benchmarks/versus.py . --this-args="--update-backend autograd" \
        -- benchmarks/train_iteration.py --json --update-backend fast

The script is this tree's, run with ``PYTHONPATH`` set to one tree's ``platform/`` and then to
the other's, alternately (baseline first), so both measure the same thing under the same load;
its last output line must be a JSON object of figures (seconds: lower is better). The machine's
speed drifts from hour to hour, so only the ratios mean anything across days: each is the median
over the pairs of that pair's ratio, with the smallest and largest.
"""

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def run_once(tree: Path, command: list[str]) -> dict[str, float]:
    """The figures the script prints on its last line, run against ``tree``'s package."""
    env = {**os.environ, "PYTHONPATH": str(tree / "platform")}
    done = subprocess.run(
        [sys.executable, *command], env=env, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed against {tree}:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("baseline", type=Path, help="a checkout of the baseline commit")
    parser.add_argument("--pairs", type=int, default=5, help="baseline, this tree: how often")
    parser.add_argument(
        "--this-args", default="", help="arguments added to this tree's runs only (last wins)"
    )
    parser.usage = "%(prog)s BASELINE [--pairs N] [--this-args ARGS] -- SCRIPT [ARGS...]"
    argv = sys.argv[1:]
    split = argv.index("--") if "--" in argv else len(argv)
    args, command = parser.parse_args(argv[:split]), argv[split + 1 :]
    if not command:
        parser.error("give the benchmark script and its arguments after --")
    baseline = args.baseline.resolve()
    if not (baseline / "platform" / "swarmcomm").is_dir():
        parser.error(f"{baseline} is not a checkout (no platform/swarmcomm)")
    pairs = []
    for index in range(args.pairs):
        old = run_once(baseline, command)
        new = run_once(HERE, [*command, *shlex.split(args.this_args)])
        pairs.append((old, new))
        print(f"pair {index + 1}: " + ", ".join(f"{k} {new[k] / old[k]:.2f}" for k in old))
    print(f"\nthis tree / baseline, median of {args.pairs} pairs [min, max]:")
    for key in pairs[0][0]:
        ratios = [new[key] / old[key] for old, new in pairs]
        old_median = statistics.median(old[key] for old, _ in pairs)
        new_median = statistics.median(new[key] for _, new in pairs)
        print(
            f"  {key:18s} {statistics.median(ratios):5.2f}  [{min(ratios):.2f}, {max(ratios):.2f}]"
            f"   ({old_median:.3f} -> {new_median:.3f})"
        )


if __name__ == "__main__":
    main()
