"""A baseline checkout against this tree in one process: training iterations of each in turn,
and the ratio (this tree / baseline) of their times.

    git worktree add ../baseline <commit>
    python benchmarks/interleaved.py ../baseline [--pairs 8] [--task edge --protocol 2d]
        [--network me-nn]

`versus.py` runs a script once per tree and pair, each in a process of its own; on a machine
whose speed drifts from second to second, a few pairs then scatter by 30 % even for identical
trees. Here both trainers live in one process and take their iterations alternately, so each
pair of iterations sees the same few seconds of the machine: the ratios of one run spread by a
few percent.

The baseline's package is copied once into the temporary directory, renamed
``swarmcomm_baseline`` (its imports rewritten), and imported beside this tree's ``swarmcomm``.
Both trainers share what is global to a process: torch's thread count (one, as a sweep worker
has) and glibc's allocator settings, which this tree's `swarmcomm.host_memory` sets for both.
So for a baseline older than that (df2d58a), the ratio leaves out what keeping large blocks in
the heap gained: it is a conservative measure of the change.
"""

import argparse
import hashlib
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import importlib  # noqa: E402

import torch  # noqa: E402

BASELINE_PACKAGE = "swarmcomm_baseline"
PARTS = {"iteration": None, "collection": "time_collect_s", "update": "time_update_s"}


def renamed_copy(tree: Path) -> Path:
    """The directory holding ``tree``'s package copied as `BASELINE_PACKAGE` (made once per
    checkout and commit, so that numba's cache beside it survives between runs)."""
    commit = subprocess.run(
        ["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
    ).stdout.strip()
    key = hashlib.sha1(f"{tree}:{commit}".encode()).hexdigest()[:12]
    root = Path(tempfile.gettempdir()) / "swarmcomm-interleaved" / key
    package = root / BASELINE_PACKAGE
    if not package.is_dir():
        staging = root.with_name(f"{key}.partial")
        shutil.rmtree(staging, ignore_errors=True)
        shutil.copytree(
            tree / "platform" / "swarmcomm",
            staging / BASELINE_PACKAGE,
            ignore=shutil.ignore_patterns("__pycache__"),
        )
        for source in (staging / BASELINE_PACKAGE).rglob("*.py"):
            text = re.sub(r"\bswarmcomm(?=[.\s])", BASELINE_PACKAGE, source.read_text())
            source.write_text(text)
        staging.rename(root)
    return root


def trainers(args: argparse.Namespace) -> dict[str, object]:
    """The baseline's trainer and this tree's, for the same configuration."""
    sys.path.insert(0, str(renamed_copy(args.baseline.resolve())))
    made = {}
    for label, package in (("baseline", BASELINE_PACKAGE), ("this tree", "swarmcomm")):
        learn = importlib.import_module(f"{package}.learn")
        extra = {"radius": args.radius} if args.radius is not None else {}
        if args.network is not None:
            extra["network"] = args.network
        config = learn.TrainConfig(
            task=args.task, protocol=args.protocol, history=args.history, seed=0, **extra
        )
        made[label] = learn.Trainer(config)
    return made


def timed_iteration(trainer) -> dict[str, float]:
    start = time.perf_counter()
    metrics = trainer.iterate()
    times = {part: metrics[key] for part, key in PARTS.items() if key}
    return {"iteration": time.perf_counter() - start, **times}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("baseline", type=Path, help="a checkout of the baseline commit")
    parser.add_argument("--pairs", type=int, default=8, help="iterations of each, in turn")
    parser.add_argument("--task", default="edge")
    parser.add_argument("--protocol", default="2d")
    parser.add_argument("--history", type=int, default=2)
    parser.add_argument("--radius", type=float, help="the link task's (default: the task's)")
    parser.add_argument("--network", help="a registered network (default: the paper's)")
    args = parser.parse_args()
    if not (args.baseline / "platform" / "swarmcomm").is_dir():
        parser.error(f"{args.baseline} is not a checkout (no platform/swarmcomm)")
    torch.set_num_threads(1)
    both = trainers(args)
    for trainer in both.values():  # compiles the kernels and warms the caches
        trainer.iterate()
    times: dict[str, list[dict[str, float]]] = {label: [] for label in both}
    for _ in range(args.pairs):
        for label, trainer in both.items():
            times[label].append(timed_iteration(trainer))
    old, new = times["baseline"], times["this tree"]
    setting = f"{args.task}/{args.protocol}/history {args.history}"
    if args.network is not None:
        setting += f"/{args.network}"
    print(f"{setting}: this tree / baseline, median of {args.pairs} pairs [min, max]:")
    for part in PARTS:
        ratios = [n[part] / o[part] for o, n in zip(old, new, strict=True)]
        old_s = statistics.median(o[part] for o in old)
        new_s = statistics.median(n[part] for n in new)
        print(
            f"  {part:12s} {statistics.median(ratios):5.2f}  [{min(ratios):.2f}, "
            f"{max(ratios):.2f}]   ({old_s:.3f} s -> {new_s:.3f} s)"
        )


if __name__ == "__main__":
    main()
