"""Sweep invocations recorded in the store, so that what was run can be shown without the files.

Every distinct invocation of a sweep (its name, resolved budget and seeds, and so its cells) has
a parent run of its own in the sweep experiment: tags ``kind = sweep``, ``sweep``, ``budget``,
``seeds`` and ``invocation`` (a hash of the name and the cells' run keys), and an artifact
``invocation.json`` listing every cell (part, variant, seed, run key, resolved config). The
dashboard, ``platform status`` and ``platform export`` rebuild a sweep from that record, so a
sweep run with ``--seeds``, ``--budget`` or since-edited files shows as it was run.
"""

import hashlib
import json
import tempfile
from dataclasses import dataclass, fields
from pathlib import Path

from mlflow.tracking import MlflowClient

from swarmcomm.learn import TrainConfig
from swarmcomm.plugins import PluginError, import_modules
from swarmcomm.runs.registry import Cell, Sweep, load_sweep, sweep_name
from swarmcomm.runs.tracking import experiment_id, search_all

RECORD = "invocation.json"


@dataclass(frozen=True)
class Invocation:
    """A recorded sweep invocation: the sweep as it was run, and its parent run."""

    sweep: Sweep
    run_id: str
    start_time: int  # ms since the epoch: the first time this invocation was run


def invocation_id(sweep: Sweep) -> str:
    """The same name and cells give the same id, whatever flags or files produced them."""
    canonical = json.dumps([sweep.name, [(c.sweep, c.variant, c.seed, c.key) for c in sweep.cells]])
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def record_invocation(client: MlflowClient, experiment: str, sweep: Sweep) -> str:
    """The invocation's parent run (created with its record on first use), set RUNNING.

    Launchers that start one invocation at the same moment may each make a parent run; readers
    (`recorded_invocations`) take the oldest.
    """
    exp_id = experiment_id(client, experiment)
    ident = invocation_id(sweep)
    found = client.search_runs(
        [exp_id], filter_string=f"tags.kind = 'sweep' and tags.invocation = '{ident}'"
    )
    if found:
        run_id = found[0].info.run_id
        client.update_run(run_id, status="RUNNING")
        return run_id
    tags = {
        "kind": "sweep",
        "sweep": sweep.name,
        "invocation": ident,
        "budget": sweep.budget,
        "seeds": str(sweep.seeds),
        "description": sweep.description,
    }
    run_id = client.create_run(exp_id, run_name=f"sweep-{sweep.label}", tags=tags).info.run_id
    record = {
        "name": sweep.name,
        "description": sweep.description,
        "parts": list(sweep.parts),
        "baseline": sweep.baseline,
        "budget": sweep.budget,
        "seeds": sweep.seeds,
        "imports": list(sweep.imports),
        "import_paths": list(sweep.import_paths),
        "cells": [
            {
                "part": c.sweep,
                "variant": c.variant,
                "seed": c.seed,
                "key": c.key,
                "config": c.config.to_dict(),
            }
            for c in sweep.cells
        ],
    }
    client.log_text(run_id, json.dumps(record), RECORD)
    return run_id


def settle_invocation(
    client: MlflowClient,
    experiment: str,
    run_id: str,
    keys: list[str],
    otherwise: str | None = None,
) -> bool:
    """End a sweep's parent run as its cells (run ``keys``) stand, with its real duration.

    When every cell has a FINISHED run, the parent ends FINISHED at the latest end of its
    cells' runs: from its first launch to its last cell, whichever launchers (or an archive's
    import) brought the cells there. Otherwise it is left as it is, or, given ``otherwise`` (a
    status), ended so at that same moment. Returns whether every cell finished.
    """
    wanted = set(keys)
    finished: set[str] = set()
    latest = client.get_run(run_id).info.start_time or 0
    for run in search_all(client, [experiment_id(client, experiment)], "tags.kind = 'cell'"):
        key, end = run.data.tags.get("run_key"), run.info.end_time
        if key not in wanted or not end:
            continue
        latest = max(latest, end)
        if run.info.status == "FINISHED":
            finished.add(key)
    if len(finished) == len(wanted):
        client.set_terminated(run_id, "FINISHED", end_time=latest)
        return True
    if otherwise is not None:
        client.set_terminated(run_id, otherwise, end_time=latest)
    return False


def recorded_invocations(
    client: MlflowClient, experiment: str, name: str | None = None
) -> list[Invocation]:
    """Every recorded invocation (of sweep ``name``), oldest first."""
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return []
    query = "tags.kind = 'sweep'" + (f" and tags.sweep = '{name}'" if name else "")
    runs = client.search_runs([exp.experiment_id], filter_string=query, max_results=1000)
    found: dict[str, Invocation] = {}
    for run in sorted(runs, key=lambda r: r.info.start_time):
        ident = run.data.tags.get("invocation")
        if ident is None or ident in found:
            # A parent run from before invocations were recorded; or a second parent of one
            # invocation, made by a launcher that started at the same moment as another.
            continue
        sweep = _recorded_sweep(client, run.info.run_id)
        if sweep is not None:
            found[ident] = Invocation(sweep, run.info.run_id, run.info.start_time)
    return list(found.values())


# (tracking URI, parent run id) -> the sweep its record describes. A record is written once,
# when its parent run is made, and never changed: each process reads it once (the dashboard
# reads every invocation on each page).
_RECORDS: dict[tuple[str, str], Sweep] = {}


def _recorded_sweep(client: MlflowClient, run_id: str) -> Sweep | None:
    key = (client.tracking_uri, run_id)
    if key not in _RECORDS:
        sweep = _read_record(client, run_id)
        if sweep is None:  # not written yet, or unreadable here: asked again next time
            return None
        _RECORDS[key] = sweep
    return _RECORDS[key]


def _read_record(client: MlflowClient, run_id: str) -> Sweep | None:
    with tempfile.TemporaryDirectory() as tmp:
        try:
            path = client.download_artifacts(run_id, RECORD, tmp)
        except Exception:  # noqa: BLE001 - a parent run killed before its record was written
            return None
        record = json.loads(Path(path).read_text())
    imports = tuple(record.get("imports", ()))
    import_paths = tuple(record.get("import_paths", ()))
    try:
        import_modules(imports, import_paths)
        return _sweep_of(record, imports, import_paths)
    except (PluginError, ValueError):  # a task or protocol this process does not have
        return None


def _sweep_of(record: dict, imports: tuple[str, ...], import_paths: tuple[str, ...]) -> Sweep:
    known = {f.name for f in fields(TrainConfig)}
    cells = tuple(
        Cell(
            c["part"],
            c["variant"],
            c["seed"],
            TrainConfig.from_dict({k: v for k, v in c["config"].items() if k in known}),
            c["key"],
        )
        for c in record["cells"]
    )
    return Sweep(
        record["name"],
        record["description"],
        cells,
        tuple(record["parts"]),
        record.get("baseline"),
        record["budget"],
        record["seeds"],
        imports,
        import_paths,
    )


def resolve_sweep(
    client: MlflowClient,
    experiment: str,
    name: str,
    seeds: int | None = None,
    budget: str | None = None,
) -> tuple[Sweep, str | None]:
    """The sweep a command means, and a note when the store holds several invocations.

    The store's record of the latest invocation of ``name`` with the given ``seeds`` and
    ``budget`` (any, when not given); the experiment file with them when none was recorded.
    """
    recorded = [
        r
        for r in recorded_invocations(client, experiment, sweep_name(name))
        if (seeds is None or r.sweep.seeds == seeds)
        and (budget is None or r.sweep.budget == budget)
    ]
    if not recorded:
        return load_sweep(name, seeds, budget), None
    latest = recorded[-1].sweep
    note = None
    if len(recorded) > 1:
        others = ", ".join(r.sweep.label for r in recorded[:-1])
        note = (
            f"{len(recorded)} invocations of {name} are recorded; showing the latest, "
            f"{latest.label} (others: {others}; pick one with --budget / --seeds)"
        )
    return latest, note
