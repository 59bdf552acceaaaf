"""``platform tune``: Optuna over the TRPO hyperparameters; ``tune-dashboard``: its studies in
optuna-dashboard."""

import argparse
import shutil
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from swarmcomm.cli.options import add_budget, add_tracking_uri, device_name, one_of, positive_int


def register(sub, tasks: Sequence[str], protocols: Sequence[str]) -> None:
    tune = sub.add_parser("tune", help="Optuna over the TRPO hyperparameters")
    tune.add_argument("task", **one_of(tasks, "task"))
    tune.add_argument("--protocol", required=True, **one_of(protocols, "PROTOCOL"))
    tune.add_argument("--history", type=positive_int, default=2, help="window length")
    tune.add_argument("--trials", type=positive_int, default=20, help="trials this command runs")
    tune.add_argument(
        "--storage", help="Optuna storage URL or journal file (default: results/optuna-journal.log)"
    )
    tune.add_argument("--workers", type=positive_int, default=1, help="trials at once")
    tune.add_argument(
        "--seeds-per-trial",
        type=positive_int,
        default=1,
        metavar="K",
        help="train each trial on seeds 0..K-1 and score the IQM of their final returns "
        "(pruning on the IQM of their current returns); default 1",
    )
    tune.add_argument("--study", help="study name (default: TASK-PROTOCOL-hH-BUDGET)")
    add_budget(tune, default="quick")
    tune.add_argument(
        "--export", metavar="FILE", help="write the best parameters as an experiment file"
    )
    add_tracking_uri(tune)
    tune.add_argument(
        "--device", type=device_name, help="where trials learn (default: auto = CUDA if any)"
    )
    tune.set_defaults(func=run)

    dashboard = sub.add_parser("tune-dashboard", help="optuna-dashboard on a tuning study")
    dashboard.add_argument("study", help="the study's name (as `platform tune` printed it)")
    dashboard.add_argument(
        "--storage", help="its Optuna storage URL or journal file (default: as `platform tune`)"
    )
    dashboard.add_argument("--port", type=int, default=8080, help="the port it listens on")
    dashboard.add_argument("--host", default="127.0.0.1", help="bind address (default: loopback)")
    dashboard.set_defaults(func=run_dashboard)


def run(args: argparse.Namespace) -> int:
    from swarmcomm.runs import tune

    study = tune.tune(
        args.task,
        args.protocol,
        args.history,
        args.trials,
        args.storage,
        args.workers,
        args.study,
        args.budget,
        args.tracking_uri,
        args.device,
        args.seeds_per_trial,
    )
    states = Counter(t.state.name for t in study.trials)
    print(
        f"study {study.study_name}: "
        + ", ".join(f"{k.lower()} {v}" for k, v in sorted(states.items()))
    )
    completed = [t for t in study.trials if t.state.name == "COMPLETE"]
    if completed:
        print(
            f"best trial {study.best_trial.number}: return {study.best_value:.1f} "
            f"{study.best_trial.params}"
        )
        if args.export:
            path = tune.export_best(
                study, Path(args.export), args.task, args.protocol, args.history, args.budget
            )
            print(f"wrote {path}")
    elif args.export:
        raise ValueError("no completed trial yet: nothing to export")
    return 0


def run_dashboard(args: argparse.Namespace) -> int:
    from swarmcomm.cli.serve import serve
    from swarmcomm.runs import tune

    storage, study_id = tune.locate_study(args.study, args.storage)
    program = shutil.which("optuna-dashboard", path=str(Path(sys.executable).parent))
    program = program or shutil.which("optuna-dashboard")
    if program is None:
        raise ValueError("optuna-dashboard is not installed (pip install optuna-dashboard)")
    command = [program, storage, "--host", args.host, "--port", str(args.port), "--quiet"]
    url = f"http://{args.host}:{args.port}/dashboard/studies/{study_id}"
    print(f"study {args.study} in optuna-dashboard: {url} (storage {storage}); Ctrl-C stops it")
    return serve(command)
