"""``platform reproduce``: the paper's grid, its evaluations, figures and report."""

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path

from swarmcomm.cli.options import (
    add_backend,
    add_placement,
    add_seeds,
    add_store,
    agents_list,
    positive_int,
)
from swarmcomm.cli.progress import make_sweep_display
from swarmcomm.learn.config import BUDGETS

FILES_BUDGET = "files"  # each experiment file at its own budget


def register(sub, tasks: Sequence[str], protocols: Sequence[str]) -> None:
    reproduce = sub.add_parser(
        "reproduce", help="the paper's grid: sweeps, swarm-size evaluations, figures, report"
    )
    reproduce.add_argument(
        "--budget",
        choices=[*BUDGETS, FILES_BUDGET],
        default="quick",
        help=f"one budget for every cell, or {FILES_BUDGET!r}: each experiment file's own "
        "(the paper's grid: 5M for the edge panels, 10M for the link panel)",
    )
    add_seeds(reproduce, default=8, help="seeds per variant")
    add_backend(reproduce)
    reproduce.add_argument("--agents", default="5,10,20,40", help="swarm sizes to evaluate")
    reproduce.add_argument(
        "--episodes", type=positive_int, default=10, help="episodes per swarm size"
    )
    reproduce.add_argument("--report", default="REPRODUCTION.md", help="the report to rewrite")
    reproduce.add_argument(
        "--figures", help="folder (default: results/figures beside the report, as its links read)"
    )
    reproduce.add_argument(
        "--no-train", action="store_true", help="write up what the store holds; train nothing"
    )
    reproduce.add_argument(
        "--no-simulate",
        action="store_true",
        help="train and evaluate nothing (implies --no-train): stop where the store lacks an "
        "evaluation the report needs; from an archive holding them all, every CPU writes the "
        "same report",
    )
    reproduce.add_argument(
        "--supplement",
        action="append",
        default=[],
        metavar="SWEEP",
        help="also train and report this sweep, at its file's settings (repeatable)",
    )
    reproduce.add_argument(
        "--force",
        action="store_true",
        help="rewrite results even from a store with fewer finished runs than the report shows",
    )
    reproduce.add_argument(
        "--spec",
        metavar="MODULE:NAME",
        help="what to reproduce: a ReportSpec in a module found in the working directory or on "
        "the Python path (default: the paper's, swarmcomm.reproduce.spec:PAPER)",
    )
    add_store(reproduce)
    add_placement(reproduce, gpus_per_cell=True)
    reproduce.set_defaults(func=run)


def load_spec(text: str | None):
    """The `ReportSpec` named ``module:attribute`` (the paper's when None)."""
    from swarmcomm.reproduce import PAPER, ReportSpec

    if text is None:
        return PAPER
    if str(Path.cwd()) not in sys.path:  # a module of one's own, in the working directory
        sys.path.insert(0, str(Path.cwd()))
    module_name, _, attribute = text.partition(":")
    try:
        spec = getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError, ValueError) as error:
        raise ValueError(f"--spec {text!r} cannot be loaded: {error}") from None
    if not isinstance(spec, ReportSpec):
        raise ValueError(f"--spec {text!r} is a {type(spec).__name__}, not a ReportSpec")
    return spec


def run(args: argparse.Namespace) -> int:
    from swarmcomm.reproduce import Options, reproduce

    options = Options(
        budget=None if args.budget == FILES_BUDGET else args.budget,
        seeds=args.seeds,
        workers=args.workers,
        backend=args.backend,
        ray_address=args.ray_address,
        sizes=agents_list(args.agents),
        episodes=args.episodes,
        report=Path(args.report),
        figures=Path(args.figures) if args.figures else None,
        tracking_uri=args.tracking_uri,
        experiment=args.experiment,
        retries=args.retries,
        train=not (args.no_train or args.no_simulate),
        simulate=not args.no_simulate,
        supplements=args.supplement,
        force=args.force,
        device=args.device,
        rollout_device=args.rollout_device,
        gpus_per_cell=args.gpus_per_cell,
    )
    spec = load_spec(args.spec)
    with make_sweep_display() as show:  # its total follows the sweep being run
        path = reproduce(options, show, log=show.print, spec=spec)
    print(path)
    return 0
