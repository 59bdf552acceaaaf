"""``platform train``, ``evaluate`` and ``export-policy``: one run, and what it learnt."""

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from swarmcomm.cli.options import (
    LazyChoices,
    add_budget,
    add_config_fields,
    add_experiment,
    add_placement,
    add_tracking_uri,
    agents_list,
    config_overrides,
    controller_names,
    network_names,
    one_of,
    positive_int,
)
from swarmcomm.cli.progress import make_progress, progress_bar
from swarmcomm.learn.config import CRITICS, UPDATE_BACKENDS
from swarmcomm.learn.devices import (
    KERNEL_PATH_VARIABLES,
    KERNEL_PATHS,
    kernel_paths_environment,
    process_kernel_paths,
)
from swarmcomm.runs import stopping
from swarmcomm.runs.stopping import SignalStop


def register(sub, tasks: Sequence[str], protocols: Sequence[str]) -> None:
    train = sub.add_parser("train", help="train a shared TRPO policy, tracked in MLflow")
    add_budget(train, help="iterations and batch profile (flags override it)")
    add_tracking_uri(train)
    add_experiment(train, "swarmcomm")
    train.add_argument("--resume", metavar="RUN_ID", help="continue a run from its checkpoint")
    add_placement(train)
    choices = {
        "task": tasks,
        "protocol": protocols,
        "critic": list(CRITICS),
        "network": LazyChoices(network_names),
        "update_backend": list(UPDATE_BACKENDS),
        "kernel_paths": list(KERNEL_PATHS),
    }
    add_config_fields(train, choices)
    train.set_defaults(func=run_train)

    evaluate = sub.add_parser(
        "evaluate", help="a trained policy, a policy file or a baseline controller on swarm sizes"
    )
    evaluate.add_argument("run_id", nargs="?", help="a run's final policy (logged to the run)")
    evaluate.add_argument("--checkpoint", metavar="PATH", help="a policy file instead of a run")
    evaluate.add_argument(
        "--controller",
        **one_of(
            LazyChoices(controller_names),
            "NAME",
            "a baseline instead: uniformly random commands, or a scripted controller "
            "(chain: the link task's chain builder)",
        ),
    )
    evaluate.add_argument("--task", default="link", **one_of(tasks, "TASK", "for --controller"))
    evaluate.add_argument("--protocol", **one_of(protocols, "PROTOCOL", "for --controller"))
    evaluate.add_argument("--agents", default="5,10,20,40", help="comma-separated swarm sizes")
    evaluate.add_argument(
        "--episodes", type=positive_int, default=10, help="episodes per swarm size"
    )
    evaluate.add_argument("--seed", type=int, default=12345, help="placements of the episodes")
    add_tracking_uri(evaluate)
    evaluate.set_defaults(func=run_evaluate)

    export = sub.add_parser(
        "export-policy", help="write a run's final policy to a small file (+ a JSON description)"
    )
    export.add_argument("run_id", help="the MLflow run whose final policy is written")
    export.add_argument("--out", required=True, help="e.g. results/policies/link-2dsp.pt")
    add_tracking_uri(export)
    export.set_defaults(func=run_export_policy)


def run_train(args: argparse.Namespace) -> int:
    from mlflow.exceptions import MlflowException

    from swarmcomm.learn import TrainConfig, budget
    from swarmcomm.runs import train as runs_train
    from swarmcomm.runs.tracking import open_store

    if args.resume:
        with contextlib.suppress(MlflowException):  # no such run: `resume` says so
            params = open_store(args.tracking_uri).get_run(args.resume).data.params
            start_with_kernel_paths(params.get("kernel_paths", "native"), args.argv)
        with stopping.handling(), resumable_hint(args.resume), make_progress() as progress:
            run_id = runs_train.resume(
                args.resume,
                args.tracking_uri,
                args.iterations,
                progress_bar(progress),
                args.device or "auto",
                args.rollout_device or "cpu",
                log=progress.console.print,
            )
        print(f"run {run_id} resumed and finished")
        return 0
    settings = budget(args.budget) if args.budget else {}
    settings.update(config_overrides(args))
    if args.episodes_per_iter is None and args.n_envs is not None:
        settings["episodes_per_iter"] = max(
            args.n_envs, settings.get("episodes_per_iter", 0) // args.n_envs * args.n_envs
        )
    config = TrainConfig().with_overrides(**settings)
    start_with_kernel_paths(config.kernel_paths, args.argv)
    started: list[str] = []
    with stopping.handling(), resumable_hint(started), make_progress() as progress:
        run_id = runs_train.train(
            config,
            args.tracking_uri,
            args.experiment,
            progress_bar(progress),
            on_start=started.append,
            log=progress.console.print,
        )
    print(f"run {run_id} finished ({config.iterations} iterations)")
    print(run_id)
    return 0


def start_with_kernel_paths(kernel_paths: str, argv: list[str]) -> None:
    """Return if this process was started with ``kernel_paths``'s variables; else run the
    command ``argv`` again in its place, in a process that is (the kernels' paths are chosen
    when torch and numba load, so they cannot change in this one)."""
    if process_kernel_paths() == kernel_paths:
        return
    environment = {k: v for k, v in os.environ.items() if k not in KERNEL_PATH_VARIABLES}
    environment.update(kernel_paths_environment(kernel_paths))
    sys.stdout.flush()
    sys.stderr.flush()
    command = [sys.executable, "-m", "swarmcomm.cli", *argv]
    os.execve(sys.executable, command, environment)


@contextlib.contextmanager
def resumable_hint(run: str | list[str]):
    """A training stopped by a signal says how to continue it (``run``: its id, or a list that
    receives it when the run starts)."""
    try:
        yield
    except SignalStop as stop:
        run_id = run if isinstance(run, str) else (run[0] if run else None)
        if run_id:
            stop.hint = f"continue with `platform train --resume {run_id}`"
        raise


def run_evaluate(args: argparse.Namespace) -> int:
    from swarmcomm.learn import TrainConfig
    from swarmcomm.learn.evaluate import evaluate_policy, evaluate_random, evaluate_scripted
    from swarmcomm.runs import train as runs_train

    agents = agents_list(args.agents)
    sources = [bool(args.run_id), bool(args.checkpoint), bool(args.controller)]
    if sum(sources) != 1:
        raise ValueError("give exactly one of RUN_ID, --checkpoint PATH or --controller NAME")
    if args.run_id:
        rows = runs_train.evaluate_run(
            args.run_id, agents, args.episodes, args.tracking_uri, args.seed
        )
    elif args.checkpoint:
        from swarmcomm.runs.policies import load_policy_file

        config, policy = load_policy_file(Path(args.checkpoint))
        rows = [evaluate_policy(policy, config, n, args.episodes, args.seed) for n in agents]
    else:
        from swarmcomm.tasks import get_task

        protocol = args.protocol or get_task(args.task).default_protocol
        config = TrainConfig(task=args.task, protocol=protocol)
        if args.controller == "random":
            rows = [evaluate_random(config, n, args.episodes, args.seed) for n in agents]
        else:
            rows = [
                evaluate_scripted(args.controller, config, n, args.episodes, args.seed)
                for n in agents
            ]
    names = list(rows[0])
    print("  ".join(f"{n:>12s}" for n in names))
    for row in rows:
        print(
            "  ".join(f"{row[n]:12.3f}" if n != "agents" else f"{int(row[n]):12d}" for n in names)
        )
    return 0


def run_export_policy(args: argparse.Namespace) -> int:
    from swarmcomm.runs.policies import export_policy

    path = export_policy(args.run_id, Path(args.out), args.tracking_uri)
    print(path)
    print(path.with_suffix(".json"))
    return 0
