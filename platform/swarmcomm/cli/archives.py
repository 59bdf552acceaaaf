"""``platform archive`` and ``import``: runs as portable files, and back into a store."""

import argparse
from collections.abc import Sequence
from pathlib import Path

from swarmcomm.cli.options import add_store, add_sweep_selection, add_tracking_uri


def register(sub, tasks: Sequence[str], protocols: Sequence[str]) -> None:
    archive = sub.add_parser(
        "archive", help="write finished runs as portable files, one per run key"
    )
    archive.add_argument("sweeps", nargs="*", metavar="SWEEP", help="every finished cell of these")
    archive.add_argument("--run", action="append", default=[], metavar="RUN_ID", help="repeatable")
    archive.add_argument("--out", required=True, help="archive folder, e.g. results/reference")
    archive.add_argument(
        "--unfinished",
        action="store_true",
        help="also snapshot the sweeps' unfinished cells (unfinished/RUN_KEY.zip, their last "
        "checkpoint), so that a sweep on another machine resumes them",
    )
    add_sweep_selection(archive)
    add_store(archive)
    archive.set_defaults(func=run_archive)

    importing = sub.add_parser("import", help="recreate archived runs in the store (idempotent)")
    importing.add_argument("source", metavar="DIR", help="an archive folder (or one run file)")
    add_tracking_uri(importing)
    importing.set_defaults(func=run_import)


def run_archive(args: argparse.Namespace) -> int:
    from swarmcomm.runs.archive import archive_runs, archive_sweeps
    from swarmcomm.runs.tracking import open_store

    if not args.sweeps and not args.run:
        raise ValueError("name at least one sweep or give --run RUN_ID")
    client = open_store(args.tracking_uri)
    out = Path(args.out)
    report = archive_runs(client, args.run, out, log=print)
    if args.sweeps:
        found = archive_sweeps(
            client,
            args.sweeps,
            out,
            args.experiment,
            args.seeds,
            args.budget,
            log=print,
            unfinished=args.unfinished,
        )
        report.written += found.written
        report.kept += found.kept
        report.extended += found.extended
        report.unfinished += found.unfinished
        report.snapshots += found.snapshots
    runs = sum(1 for name in report.written if name.endswith(".zip"))
    print(
        f"archived {runs} runs to {out} ({len(report.kept)} were there already, "
        + (f"{len(report.extended)} given their later records, " if report.extended else "")
        + f"{len(report.unfinished)} cells not finished"
        + (f", {len(report.snapshots)} unfinished snapshots written)" if args.unfinished else ")")
    )
    return 0


def run_import(args: argparse.Namespace) -> int:
    from swarmcomm.runs.archive import import_archive
    from swarmcomm.runs.tracking import open_store

    client = open_store(args.tracking_uri)
    report = import_archive(client, Path(args.source), log=print)
    extra = f", {len(report.extended)} of them given later records" if report.extended else ""
    if report.other_trainings:
        extra += f", {len(report.other_trainings)} of them other trainings of the same cells, kept"
    if report.resumable:
        extra += f", {len(report.resumable)} unfinished cells to resume"
    print(
        f"imported {len(report.runs)} runs and {len(report.invocations)} sweep invocations "
        f"from {args.source} ({len(report.present)} runs were in the store already{extra})"
    )
    return 0
