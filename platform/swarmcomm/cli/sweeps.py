"""``platform sweep``, ``status``, ``export`` and ``list``: named grids of runs."""

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from swarmcomm.cli.options import (
    add_backend,
    add_placement,
    add_store,
    add_sweep_selection,
)
from swarmcomm.cli.progress import make_sweep_display
from swarmcomm.runs.paths import results_dir


def register(sub, tasks: Sequence[str], protocols: Sequence[str]) -> None:
    listing = sub.add_parser("list", help="show the tasks, protocols, networks and sweeps")
    listing.set_defaults(func=run_list)

    sweep = sub.add_parser("sweep", help="train every cell of a named sweep (resumable)")
    sweep.add_argument(
        "name", help="a sweep's name (experiments/NAME.toml) or an experiment file's path"
    )
    add_backend(sweep)
    add_sweep_selection(sweep)
    sweep.add_argument("--dry-run", action="store_true", help="list the cells, train nothing")
    add_store(sweep)
    add_placement(sweep, gpus_per_cell=True)
    sweep.set_defaults(func=run_sweep)

    status = sub.add_parser("status", help="the state of every cell of a sweep")
    status.add_argument(
        "name", help="a sweep's name (experiments/NAME.toml) or an experiment file's path"
    )
    add_sweep_selection(status)
    add_store(status)
    status.set_defaults(func=run_status)

    export = sub.add_parser("export", help="paper-style figures and aggregated curves of a sweep")
    export.add_argument(
        "sweep", help="a sweep's name (experiments/NAME.toml) or an experiment file's path"
    )
    export.add_argument(
        "--format",
        nargs="+",
        choices=["png", "svg", "csv"],
        default=["png", "csv"],
        help="figures (png, svg) and the aggregated curves (csv)",
    )
    export.add_argument(
        "--x", choices=["iteration", "env_steps"], default="iteration", help="the x axis"
    )
    export.add_argument("--out", help="folder (default: results/exports)")
    add_sweep_selection(export)
    add_store(export)
    export.set_defaults(func=run_export)


def run_sweep(args: argparse.Namespace) -> int:
    from swarmcomm.runs.registry import load_sweep, unique_cells

    sweep = load_sweep(args.name, args.seeds, args.budget, args.device, args.rollout_device)
    cells = unique_cells(sweep)
    if args.dry_run:
        print(f"sweep {sweep.name}: {len(sweep.cells)} cells, {len(cells)} unique trainings")
        for cell in cells:
            print(f"  {cell.sweep:14s} {cell.variant:10s} seed {cell.seed}  key {cell.key}")
        return 0
    refuse_unsupported_backends(cells)
    from swarmcomm.runs.cell_states import cell_states
    from swarmcomm.runs.executors import make_executor
    from swarmcomm.runs.sweep import run_sweep
    from swarmcomm.runs.tracking import open_store

    executor = make_executor(args.backend, args.ray_address, args.workers, args.gpus_per_cell)
    try:
        with make_sweep_display(len(cells)) as show:
            counts = run_sweep(
                sweep, executor, args.tracking_uri, args.experiment, args.retries, show
            )
    finally:
        executor.shutdown()
    print(
        f"sweep {sweep.name}: {counts['finished']} finished, {counts['failed']} failed "
        f"of {len(cells)} cells"
    )
    if counts["failed"]:
        states = cell_states(open_store(args.tracking_uri), args.experiment, cells)
        for cell in cells:
            if states[cell.key].status != "finished":
                why = states[cell.key].reason or "no reason recorded"
                print(f"  failed: {cell.sweep}/{cell.variant} seed {cell.seed}: {why}")
    return 0 if counts["failed"] == 0 else 1


def refuse_unsupported_backends(cells) -> None:
    """`Unsupported` (exit 2, one line) before anything trains, for a cell that asks for
    ``update_backend = "fast"`` on a network the accelerators do not support."""
    from swarmcomm.runs.registry import run_key

    asking = {  # one cell of each configuration but its seed
        run_key(cell.config.with_overrides(seed=0)): cell
        for cell in cells
        if cell.config.update_backend == "fast"
    }
    if not asking:
        return
    from swarmcomm.learn.accelerate.stages import Unsupported
    from swarmcomm.learn.trainer import planned_backend

    for cell in asking.values():
        try:
            planned_backend(cell.config)
        except Unsupported as error:
            raise Unsupported(f"cell {cell.sweep}/{cell.variant}: {error}") from None


def run_status(args: argparse.Namespace) -> int:
    from swarmcomm.runs.cell_states import STATUSES, cell_states
    from swarmcomm.runs.registry import unique_cells
    from swarmcomm.runs.tracking import open_store

    client = open_store(args.tracking_uri)
    sweep = resolved(client, args.experiment, args.name, args.seeds, args.budget)
    cells = unique_cells(sweep)
    states = cell_states(client, args.experiment, cells)
    print(
        f"{'sweep':14s} {'variant':10s} {'seed':>4s}  {'state':9s} {'iter':>5s} "
        f"{'return':>10s}  run"
    )
    for cell in cells:
        st = states[cell.key]
        ret = "" if st.latest_return is None else f"{st.latest_return:10.1f}"
        origin = f"  (imported from {st.imported_from})" if st.imported_from else ""
        if st.continued_from:
            origin = f"  (continued from {st.continued_from})"
        print(
            f"{cell.sweep:14s} {cell.variant:10s} {cell.seed:4d}  {st.status:9s} "
            f"{st.iterations:5d} {ret:>10s}  {st.run_id or ''}{origin}"
        )
    counts = {s: sum(1 for c in cells if states[c.key].status == s) for s in STATUSES}
    print("  ".join(f"{k} {v}" for k, v in counts.items()))
    archived = sum(
        1 for c in cells if states[c.key].imported_from and states[c.key].status == "finished"
    )
    if archived:
        print(f"{archived} of the finished runs came from an archive (platform import)")
    failed = [c for c in cells if states[c.key].status in ("failed", "dead")]
    for cell in failed:
        why = states[cell.key].reason or "no reason recorded"
        print(f"why {cell.sweep}/{cell.variant} seed {cell.seed} failed: {why}")
    return 0


def resolved(client, experiment: str, name: str, seeds: int | None, budget: str | None):
    """The sweep as recorded in the store (see `resolve_sweep`); says which when several are."""
    from swarmcomm.runs.invocations import resolve_sweep

    sweep, note = resolve_sweep(client, experiment, name, seeds, budget)
    if note:
        print(f"note: {note}", file=sys.stderr)
    return sweep


def run_export(args: argparse.Namespace) -> int:
    from swarmcomm.analysis import (
        final_performance,
        final_values,
        learning_curves,
        metric_histories,
        sweep_runs,
    )
    from swarmcomm.analysis.figures import return_label, save_panels
    from swarmcomm.runs.tracking import open_store

    client = open_store(args.tracking_uri)
    sweep = resolved(client, args.experiment, args.sweep, args.seeds, args.budget)
    runs = sweep_runs(client, sweep)
    histories = metric_histories(client, list(runs["run_id"].dropna()))
    curves = learning_curves(runs, histories, x=args.x)
    if curves.empty:
        raise ValueError(
            f"sweep {args.sweep!r} has no recorded runs yet: run "
            f"`platform sweep {args.sweep}` first"
        )
    out = Path(args.out) if args.out else results_dir() / "exports"
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in args.format:
        if fmt == "csv":
            curves.to_csv(out / f"{sweep.name}-curves.csv", index=False)
            finals = final_performance(final_values(runs, histories))
            finals.to_csv(out / f"{sweep.name}-final.csv", index=False)
            written += [out / f"{sweep.name}-curves.csv", out / f"{sweep.name}-final.csv"]
        else:
            path = out / f"{sweep.name}.{fmt}"
            written.append(save_panels(curves, path, args.x, return_label(sweep)))
    for path in written:
        print(path)
    return 0


def run_list(args: argparse.Namespace) -> int:
    from swarmcomm.learn.models import NETWORKS
    from swarmcomm.protocols import available_protocols
    from swarmcomm.runs.registry import list_sweeps, load_sweep, unique_cells
    from swarmcomm.tasks import available_tasks

    sweeps = list_sweeps()
    tasks, protocols, networks = available_tasks(), available_protocols(), dict(NETWORKS)
    width = max(len(name) for name in [*tasks, *protocols, *networks, *sweeps])
    print("tasks:")
    for name, task in tasks.items():
        print(f"  {name:{width}s}  {task.description}")
        for metric in task.metrics:
            direction = "higher is better" if metric.higher_is_better else "lower is better"
            print(f"  {'':{width}s}    metric {metric.name}: {metric.description} ({direction})")
    print("protocols:")
    for name, protocol in protocols.items():
        print(f"  {name:{width}s}  {protocol.description}")
    print("networks:")
    for name, network in networks.items():
        print(f"  {name:{width}s}  {network.description}")
        for option in network.options:
            default = f"default {option.default!r}"
            print(f"  {'':{width}s}    option {option.name}: {option.doc} ({default})")
    print("sweeps:")
    for name in sweeps:
        sweep = load_sweep(name)
        print(f"  {name:{width}s}  {len(unique_cells(sweep)):3d} cells  {sweep.description}")
    return 0
