"""`platform archive` / `platform import`: finished runs as files, recreated in another store.

Real smoke sweeps in real sqlite stores; the imported runs are checked against the originals
point by point, and then used as a user would: by a sweep, `status`, `evaluate` and `demo`.
"""

import json
import math
import shutil
import sqlite3
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from mlflow.entities import Metric
from mlflow.tracking import MlflowClient

from helpers import client_for, tracking_server
from swarmcomm.cli import main
from swarmcomm.learn import load_policy
from swarmcomm.runs.archive import (
    FORMAT,
    RUNS,
    SWEEPS,
    archive_sweeps,
    import_archive,
    read_run_file,
)
from swarmcomm.runs.archive.importing import insert_new_metrics, log_metrics_by_batches
from swarmcomm.runs.executors import LocalExecutor
from swarmcomm.runs.invocations import recorded_invocations
from swarmcomm.runs.registry import load_sweep, unique_cells
from swarmcomm.runs.sweep import SWEEP_EXPERIMENT, cell_states, run_sweep
from swarmcomm.runs.tracking import load_checkpoint


def cell_runs(client: MlflowClient) -> dict[str, object]:
    """Run key -> the finished cell run of that key."""
    exp = client.get_experiment_by_name(SWEEP_EXPERIMENT)
    runs = client.search_runs([exp.experiment_id], "tags.kind = 'cell'", max_results=1000)
    return {r.data.tags["run_key"]: r for r in runs if r.info.status == "FINISHED"}


def histories(client: MlflowClient, run) -> dict[str, list[tuple[int, float, int]]]:
    return {
        name: sorted((m.step, m.value, m.timestamp) for m in client.get_metric_history(run, name))
        for name in client.get_run(run).data.metrics
    }


def mkdir(path: Path) -> Path:
    path.mkdir(exist_ok=True)
    return path


def snapshot(client: MlflowClient) -> list:
    """Everything a user could see change in a store: every run (deleted ones too), its status,
    params, tags, metric histories and artifact names."""
    rows = []
    for exp in client.search_experiments():
        runs = client.search_runs([exp.experiment_id], run_view_type=3, max_results=1000)
        for run in runs:
            run_id = run.info.run_id
            artifacts = sorted(a.path for a in client.list_artifacts(run_id))
            rows.append(
                (
                    exp.name,
                    run_id,
                    run.info.status,
                    run.info.lifecycle_stage,
                    sorted(run.data.params.items()),
                    sorted(run.data.tags.items()),
                    sorted(histories(client, run_id).items()),
                    artifacts,
                )
            )
    return sorted(rows)


@pytest.fixture(scope="module")
def archived(filled_store, tmp_path_factory) -> Path:
    """The smoke sweep of the shared store, archived with `platform archive smoke`."""
    out = tmp_path_factory.mktemp("archive") / "reference"
    mp = pytest.MonkeyPatch()
    mp.setenv("SWARMCOMM_RESULTS", str(filled_store / "results"))
    try:
        assert main(["archive", "smoke", "--out", str(out)]) == 0
    finally:
        mp.undo()
    return out


def test_an_archive_holds_one_file_per_run_key_and_the_sweep(filled_store, archived):
    source = cell_runs(client_for(filled_store))
    files = sorted(p.stem for p in (archived / RUNS).iterdir())
    assert files == sorted(source)  # every finished cell, named by its run key
    assert [p.name.split("-")[0] for p in (archived / SWEEPS).iterdir()] == ["smoke"]
    with zipfile.ZipFile(next((archived / RUNS).iterdir())) as archive:
        names = set(archive.namelist())
        assert json.loads(archive.read("run.json"))["format"] == FORMAT
    assert {"run.json", "metrics.json", "artifacts/config.json", "artifacts/curve.csv"} <= names
    assert "artifacts/checkpoints/last.pt" in names
    assert not any("iter_" in name for name in names)  # the final policy only


def test_import_recreates_every_run_point_by_point(filled_store, archived, store):
    source, target = client_for(filled_store), client_for(store)
    assert main(["import", str(archived)]) == 0
    originals, copies = cell_runs(source), cell_runs(target)
    assert sorted(copies) == sorted(originals)
    for key, original in originals.items():
        copy = copies[key]
        assert copy.info.run_id != original.info.run_id
        assert copy.info.status == "FINISHED"
        assert (copy.info.start_time, copy.info.end_time) == (
            original.info.start_time,
            original.info.end_time,
        )
        assert copy.data.params == original.data.params
        tags = dict(copy.data.tags)
        assert tags.pop("imported_from") == str(archived)
        assert tags.pop("source_run_id") == original.info.run_id
        assert tags.pop("mlflow.parentRunId") != original.data.tags["mlflow.parentRunId"]
        expected = {k: v for k, v in original.data.tags.items() if k != "mlflow.parentRunId"}
        assert tags == expected
        assert histories(target, copy.info.run_id) == histories(source, original.info.run_id)
        for name in ("config.json", "curve.csv"):
            ours = target.download_artifacts(copy.info.run_id, name, str(mkdir(store / "a")))
            theirs = source.download_artifacts(original.info.run_id, name, str(mkdir(store / "b")))
            assert Path(ours).read_bytes() == Path(theirs).read_bytes()
        _, ours = load_policy(load_checkpoint(target, copy.info.run_id))
        _, theirs = load_policy(load_checkpoint(source, original.info.run_id))
        for a, b in zip(ours.state_dict().values(), theirs.state_dict().values(), strict=True):
            assert torch.equal(a, b)
    # The sweep that trained them is recorded too, so the dashboard and status show it as run.
    [invocation] = recorded_invocations(target, SWEEP_EXPERIMENT, "smoke")
    assert {c.key for c in invocation.sweep.cells} == set(originals)
    for copy in copies.values():
        assert copy.data.tags["mlflow.parentRunId"] == invocation.run_id


def tricky_points() -> list[Metric]:
    """2,400 points over three batches of MLflow's: NaN, both infinities, a point repeated in
    its batch, steps logged twice (later timestamp; same timestamp, larger value) and a key
    whose latest step is not its last point."""
    rng = np.random.default_rng(0)
    points = [
        Metric("return_mean", float(v), 1000 + s, s) for s, v in enumerate(rng.normal(size=800))
    ]
    points += [Metric("edges", float(v), 5000, s) for s, v in enumerate(rng.normal(size=790))]
    points[10] = Metric("return_mean", math.nan, 1010, 10)
    points[11] = Metric("return_mean", math.inf, 1011, 11)
    points[12] = Metric("return_mean", -math.inf, 1012, 12)
    points.insert(20, points[19])  # repeated within its batch: kept once
    points += [Metric("edges", 0.5, 5001, 789), Metric("edges", 2.5, 5001, 789)]  # ties
    points += [Metric("edges", 9.0, 4000, 3)]  # logged last, not the latest
    points += [Metric("too_close", math.nan, 7000, s) for s in range(790, 798)]  # NaN latest
    return points


def metric_rows(db: Path, run_id: str) -> tuple[list, list]:
    """The run's rows of MLflow's metrics and latest_metrics tables, sorted."""
    with sqlite3.connect(db) as connection:
        return tuple(
            sorted(
                connection.execute(
                    f"SELECT key, value, timestamp, step, is_nan FROM {table} WHERE run_uuid = ?",
                    (run_id,),
                ).fetchall()
            )
            for table in ("metrics", "latest_metrics")
        )


def test_an_imports_one_insert_writes_the_rows_mlflows_batches_write(tmp_path):
    """The import's metrics on a local store (`insert_new_metrics`) against the same points
    through MLflow's `log_batch`, in two runs of one real sqlite store: the same rows in both
    metric tables, and the same latest values and histories through MLflow."""
    from swarmcomm.runs.tracking import open_store

    db = tmp_path / "mlflow.db"
    client = open_store(f"sqlite:///{db}")
    experiment = client.create_experiment("metrics")
    batched, inserted = (client.create_run(experiment).info.run_id for _ in range(2))
    points = tricky_points()
    log_metrics_by_batches(client, batched, points)
    insert_new_metrics(client._tracking_client.store, inserted, points)
    rows, latest = metric_rows(db, inserted)
    assert (rows, latest) == metric_rows(db, batched)
    assert len(rows) == len(points) - 1 and len(latest) == 3
    by_key = {key: (value, timestamp, step) for key, value, timestamp, step, _ in latest}
    assert by_key["edges"] == (2.5, 5001, 789)
    ours, theirs = client.get_run(inserted).data.metrics, client.get_run(batched).data.metrics
    assert ours.keys() == theirs.keys() and math.isnan(ours["too_close"])
    assert {k: v for k, v in ours.items() if k != "too_close"} == {
        k: v for k, v in theirs.items() if k != "too_close"
    }
    assert repr(histories(client, inserted)) == repr(histories(client, batched))  # NaN too


def cell_name(run) -> str:
    tags = run.data.tags
    return f"{tags['sweep']}/{tags['variant']}/s{run.data.params['seed']} #{tags['run_key'][:6]}"


def test_cell_runs_are_named_by_sweep_variant_and_seed_and_the_sweep_lasts_as_its_cells(
    filled_store,
):
    client = client_for(filled_store)
    runs = list(cell_runs(client).values())
    names = [run.info.run_name for run in runs]
    assert len(set(names)) == len(names) == 4
    assert names == [cell_name(run) for run in runs]  # e.g. smoke/2d/s0 #3f2a91
    [invocation] = recorded_invocations(client, SWEEP_EXPERIMENT, "smoke")
    parent = client.get_run(invocation.run_id).info
    assert parent.status == "FINISHED"
    assert parent.end_time == max(run.info.end_time for run in runs)


def rewrite_run_file(path: Path, change) -> None:
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    run = json.loads(members["run.json"])
    change(run)
    members["run.json"] = json.dumps(run).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


def test_an_imported_sweep_ends_as_its_cells_did_and_its_cells_get_readable_names(
    archived, tmp_path
):
    """An invocation archived while it ran (or after a stop) was imported KILLED after 0 ms,
    and cells kept the names they were archived with (``edge-2d-h2-s0``, the same for every
    sweep)."""
    out = tmp_path / "archive"
    shutil.copytree(archived, out)
    [sweep_file] = (out / SWEEPS).iterdir()
    record = json.loads(sweep_file.read_text())
    record.update(status="RUNNING", end_time=None)
    sweep_file.write_text(json.dumps(record))
    for path in (out / RUNS).iterdir():
        rewrite_run_file(path, lambda run: run.update(run_name="edge-2d-h2-s0"))

    client = open_store_at(tmp_path / "whole")
    import_archive(client, out)
    copies = list(cell_runs(client).values())
    assert [run.info.run_name for run in copies] == [cell_name(run) for run in copies]
    [invocation] = recorded_invocations(client, SWEEP_EXPERIMENT, "smoke")
    parent = client.get_run(invocation.run_id).info
    assert parent.status == "FINISHED"
    assert parent.end_time == max(run.info.end_time for run in copies) > parent.start_time

    sorted((out / RUNS).iterdir())[0].unlink()  # a cell the archive does not hold
    client = open_store_at(tmp_path / "partial")
    import_archive(client, out)
    [invocation] = recorded_invocations(client, SWEEP_EXPERIMENT, "smoke")
    parent = client.get_run(invocation.run_id).info
    assert parent.status == "KILLED"
    ends = [run.info.end_time for run in cell_runs(client).values()]
    assert parent.end_time == max(ends) > parent.start_time


def test_importing_twice_changes_nothing(archived, store):
    client = client_for(store)
    assert main(["import", str(archived)]) == 0
    before = snapshot(client)
    assert main(["import", str(archived)]) == 0
    assert snapshot(client) == before
    # Archiving the imported runs again (a sweep continued here) finds each one archived.
    lines = []
    report = archive_sweeps(client, ["smoke"], archived, log=lines.append)
    assert (report.written, len(report.kept), lines) == ([], 4, [])


def test_an_archive_grows_by_adding_files_and_never_rewrites_one(filled_store, archived, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(archived, out)
    files = sorted((out / RUNS).iterdir())
    with zipfile.ZipFile(files[0]) as archive:  # as if another machine trained this cell
        members = {name: archive.read(name) for name in archive.namelist()}
    run = json.loads(members["run.json"])
    members["run.json"] = json.dumps({**run, "source_run_id": "elsewhere"}).encode()
    with zipfile.ZipFile(files[0], "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    removed = files[1].read_bytes()
    files[1].unlink()
    lines = []
    report = archive_sweeps(client_for(filled_store), ["smoke"], out, log=lines.append)
    assert report.written == [f"{RUNS}/{files[1].name}"]
    kept = [line for line in lines if line.startswith("  kept")]
    assert kept == [
        f"  kept {RUNS}/{files[0].name}: it holds run elsewhere, not the store's run "
        f"{run['source_run_id']} of the same cell (an archive never rewrites a file)"
    ]
    assert files[1].read_bytes() == removed  # the same run gives the same bytes
    for path, stamp in stamps.items():
        if path != files[1]:
            assert path.stat().st_mtime_ns == stamp


def test_an_evaluation_after_archiving_is_added_to_the_run_file_and_to_earlier_imports(
    archived, store, tmp_path, capsys
):
    """A run evaluated on other swarm sizes after its file was written (as `platform reproduce`
    does) gets the evaluation added to its file, the rest of the file as it was; a store that
    imported the file before gets it by importing again, and a third import changes nothing."""
    out = tmp_path / "grown"
    shutil.copytree(archived, out)
    client = client_for(store)
    import_archive(client, archived)
    run = next(iter(cell_runs(client).values()))
    key = run.data.tags["run_key"]
    path = out / RUNS / f"{key}.zip"
    before = read_run_file(path)
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p != path}
    assert main(["evaluate", run.info.run_id, "--agents", "3", "--episodes", "1"]) == 0

    evaluation = {n for n in client.get_run(run.info.run_id).data.metrics if n.startswith("eval_")}
    assert evaluation and all(n.endswith("_n3") for n in evaluation)

    lines = []
    report = archive_sweeps(client, ["smoke"], out, log=lines.append)
    assert (report.written, report.extended) == ([], [f"{RUNS}/{path.name}"])
    added = f"added {len(evaluation)} metrics, 1 artifact"
    assert lines == [f"  ^ {RUNS}/{path.name}  {run.info.run_name} ({added})"]
    after = read_run_file(path)
    assert set(after.metrics) - set(before.metrics) == evaluation
    assert {name: after.metrics[name] for name in before.metrics} == before.metrics
    assert set(after.artifacts) - set(before.artifacts) == {"evaluation.json"}
    assert (after.params, after.tags) == (before.params, before.tags)
    for other, stamp in stamps.items():
        assert other.stat().st_mtime_ns == stamp
    assert archive_sweeps(client, ["smoke"], out).extended == []  # nothing new: kept as it is

    earlier = open_store_at(mkdir(tmp_path / "earlier"))  # imported the file before it grew
    import_archive(earlier, archived)
    capsys.readouterr()
    assert main(["import", str(out), "--tracking-uri", earlier.tracking_uri]) == 0
    assert "1 of them given later records" in capsys.readouterr().out
    grown = cell_runs(earlier)[key]
    assert evaluation <= set(grown.data.metrics)
    assert "evaluation.json" in {a.path for a in earlier.list_artifacts(grown.info.run_id)}
    settled = snapshot(earlier)
    assert import_archive(earlier, out).extended == []
    assert snapshot(earlier) == settled


def test_an_evaluation_made_again_reaches_the_file_and_every_import_with_its_later_value(
    archived, store, tmp_path
):
    """Evaluated again after its file holds an evaluation (by other code, or on another CPU:
    another value), a run's file gains the later points and keeps the earlier ones; a fresh
    import and one that imported the earlier file both read the later value."""
    out = tmp_path / "grown"
    shutil.copytree(archived, out)
    client = client_for(store)
    import_archive(client, archived)
    run = next(iter(cell_runs(client).values()))
    run_id, key, name = run.info.run_id, run.data.tags["run_key"], "eval_return_mean_n3"
    assert main(["evaluate", run_id, "--agents", "3", "--episodes", "1"]) == 0
    archive_sweeps(client, ["smoke"], out)
    earlier = open_store_at(mkdir(tmp_path / "earlier"))
    import_archive(earlier, out)  # holds the first evaluation
    (first,) = client.get_metric_history(run_id, name)
    client.log_metric(run_id, name, first.value + 1.0, first.timestamp + 1000, first.step)

    assert archive_sweeps(client, ["smoke"], out).extended == [f"{RUNS}/{key}.zip"]
    history = read_run_file(out / RUNS / f"{key}.zip").metrics[name]
    assert history["value"] == [first.value, first.value + 1.0]
    assert history["timestamp"] == [first.timestamp, first.timestamp + 1000]
    fresh = open_store_at(mkdir(tmp_path / "fresh"))
    import_archive(fresh, out)
    assert cell_runs(fresh)[key].data.metrics[name] == first.value + 1.0
    assert import_archive(earlier, out).extended
    assert cell_runs(earlier)[key].data.metrics[name] == first.value + 1.0
    assert len(earlier.get_metric_history(cell_runs(earlier)[key].info.run_id, name)) == 2


def bad_archive(archived: Path, tmp_path: Path, how: str) -> tuple[Path, Path]:
    """A copy of the archive with one file made bad in the way named; (folder, bad file)."""
    out = tmp_path / f"bad-{how}"
    shutil.copytree(archived, out)
    path = sorted((out / RUNS).iterdir())[-1]
    if how == "truncated":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    else:
        with zipfile.ZipFile(path) as archive:
            members = {name: archive.read(name) for name in archive.namelist()}
        run = json.loads(members["run.json"])
        if how == "newer format":
            run["format"] = FORMAT + 1
        else:  # the same run key with other params
            run["params"]["max_kl"] = "0.5"
        members["run.json"] = json.dumps(run).encode()
        with zipfile.ZipFile(path, "w") as archive:
            for name, content in members.items():
                archive.writestr(name, content)
    return out, path


def test_a_cell_finished_in_another_training_keeps_the_stores_run_and_says_so(
    archived, store, tmp_path, capsys
):
    """An archive whose file holds another training of a cell the store finished (a cell trained
    anew and the file replaced, or trained here too): the store's run stays, named in a line."""
    client = client_for(store)
    assert main(["import", str(archived)]) == 0
    before = snapshot(client)
    other = tmp_path / "other"
    shutil.copytree(archived, other)
    path = sorted((other / RUNS).iterdir())[0]
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    run = json.loads(members["run.json"])
    run["source_run_id"] = "0" * 32  # trained elsewhere, under the same run key and params
    members["run.json"] = json.dumps(run).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    capsys.readouterr()
    assert main(["import", str(other)]) == 0
    out = capsys.readouterr().out
    kept = [line for line in out.splitlines() if line.startswith("  = ")]
    assert len(kept) == 1 and kept[0].startswith(f"  = {path.stem} ")
    assert "1 of them other trainings of the same cells, kept" in out
    assert snapshot(client) == before


@pytest.mark.parametrize("how", ["newer format", "truncated", "other params"])
def test_a_bad_archive_gets_a_one_line_error_and_changes_nothing(
    archived, store, tmp_path, capsys, how
):
    client = client_for(store)
    # The store already holds part of the archive, so a conflict has something to conflict with.
    first = sorted((archived / RUNS).iterdir())
    assert main(["import", str(first[-1])]) == 0
    before = snapshot(client)
    capsys.readouterr()
    bad, path = bad_archive(archived, tmp_path, how)
    if how == "other params":  # the file the store holds, edited
        path = bad / RUNS / first[-1].name
    assert main(["import", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err, err
    expected = {
        "newer format": "newer swarmcomm",
        "truncated": "truncated",
        "other params": "other params (max_kl",
    }
    assert expected[how] in err
    assert snapshot(client) == before


def test_a_sweep_continues_on_another_store_where_the_archive_stopped(
    filled_store, store, tmp_path, capsys, monkeypatch
):
    """Half a sweep archived on one machine, imported on another: only the rest trains."""
    monkeypatch.delenv("SWARMCOMM_EXPERIMENTS")  # the repository's smoke sweep
    source = client_for(filled_store)
    keys = sorted(cell_runs(source))
    out = tmp_path / "half"
    runs = [cell_runs(source)[key].info.run_id for key in keys[:2]]
    monkey = pytest.MonkeyPatch()
    monkey.setenv("SWARMCOMM_RESULTS", str(filled_store / "results"))
    try:
        assert main(["archive", "--out", str(out), "--run", runs[0], "--run", runs[1]]) == 0
    finally:
        monkey.undo()
    target = client_for(store)
    import_archive(target, out)
    imported = {key: run.info.run_id for key, run in cell_runs(target).items()}
    executor = LocalExecutor(2)
    try:
        counts = run_sweep(load_sweep("smoke"), executor)
    finally:
        executor.shutdown()
    assert counts["finished"] == 4
    after = cell_runs(target)
    assert {key: after[key].info.run_id for key in imported} == imported  # not trained again
    exp = target.get_experiment_by_name(SWEEP_EXPERIMENT)
    cells = target.search_runs([exp.experiment_id], "tags.kind = 'cell'")
    assert len(cells) == 4  # two imported, two trained
    capsys.readouterr()
    assert main(["status", "smoke"]) == 0
    status = capsys.readouterr().out
    assert status.count(f"(imported from {out})") == 2
    assert "2 of the finished runs came from an archive" in status
    states = cell_states(target, SWEEP_EXPERIMENT, unique_cells(load_sweep("smoke")))
    assert sorted(s.imported_from is not None for s in states.values()) == [0, 0, 1, 1]


def test_an_imported_run_is_evaluated_and_watched_but_not_resumed(archived, store, capsys):
    client = client_for(store)
    import_archive(client, archived)
    run_id = next(iter(cell_runs(client).values())).info.run_id
    assert main(["evaluate", run_id, "--agents", "3", "--episodes", "1"]) == 0
    assert "eval_return_mean_n3" in client.get_run(run_id).data.metrics
    gif = store / "replay.gif"
    assert main(["demo", "--run", run_id, "--steps", "10", "--out", str(gif)]) == 0
    assert gif.stat().st_size > 0
    capsys.readouterr()
    assert main(["train", "--resume", run_id]) == 2
    assert "final policy only" in capsys.readouterr().err


def test_import_into_a_tracking_server(archived, tmp_path, capsys):
    """`platform import --tracking-uri http://...`: a real MLflow server (artifacts proxied)."""
    with tracking_server(tmp_path) as uri:
        for _ in range(2):  # the second import finds everything there
            assert main(["import", str(archived), "--tracking-uri", uri]) == 0
        out = capsys.readouterr().out
        assert "imported 4 runs and 1 sweep invocations" in out
        assert "imported 0 runs and 0 sweep invocations" in out
        client = MlflowClient(uri)
        runs = cell_runs(client)
        assert len(runs) == 4
        run = next(iter(runs.values()))
        load_policy(load_checkpoint(client, run.info.run_id))  # the policy, through the server
        assert histories(client, run.info.run_id)["return_mean"]  # a whole history
        assert main(["status", "smoke", "--tracking-uri", uri]) == 0
        assert "finished 4  running 0" in capsys.readouterr().out


def test_a_sqlite_file_path_is_a_tracking_uri(archived, tmp_path, monkeypatch, capsys):
    """`--tracking-uri other/mlflow.db`, a path like the default's: the sqlite store in that
    file (relative to the working directory), not MLflow's retired file store."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    assert main(["import", str(archived), "--tracking-uri", "other/mlflow.db"]) == 0
    assert "imported 4 runs" in capsys.readouterr().out
    assert len(cell_runs(open_store_at(tmp_path / "other"))) == 4
    assert main(["status", "smoke", "--tracking-uri", str(tmp_path / "other/mlflow.db")]) == 0
    assert "finished 4  running 0" in capsys.readouterr().out
    assert not (tmp_path / "results").exists()  # the default store untouched


CARRY = """
budget = "smoke"
seeds = 1
[overrides]
iterations = 4
checkpoint_every = 2
[grid]
task = ["edge"]
protocol = ["sensor"]
history = [2]
"""


def test_an_unfinished_cell_continues_on_another_store(tmp_path, monkeypatch, capsys):
    """A cell cut off at iteration 3 (checkpoint at 2) is snapshot with `--unfinished`; on a new
    store the sweep resumes it from that checkpoint and ends where a straight training ends."""
    from swarmcomm.runs import train as runs_train
    from swarmcomm.runs.cell_worker import CellJob, cell_tags
    from swarmcomm.runs.invocations import record_invocation
    from swarmcomm.runs.train import StopTraining

    experiment_file = tmp_path / "carry.toml"
    experiment_file.write_text(CARRY)
    sweep = load_sweep(str(experiment_file))
    [cell] = unique_cells(sweep)
    stores = {name: tmp_path / name for name in ("first", "second", "straight")}

    def use(name: str) -> MlflowClient:
        monkeypatch.setenv("SWARMCOMM_RESULTS", str(stores[name]))
        return open_store_at(stores[name])

    client = use("first")
    parent = record_invocation(client, SWEEP_EXPERIMENT, sweep)
    job = CellJob(
        cell.config.to_dict(), cell.key, cell.sweep, cell.variant, "", "", parent, None, 1
    )

    def session_ends(iteration: int, total: int, metrics: dict) -> None:
        if iteration == 3:
            raise StopTraining("the machine went away")

    with pytest.raises(StopTraining):
        runs_train.train(
            cell.config, None, SWEEP_EXPERIMENT, progress=session_ends, tags=cell_tags(job)
        )
    archive = tmp_path / "archive"
    assert main(["archive", str(experiment_file), "--out", str(archive), "--unfinished"]) == 0
    assert [p.name for p in (archive / "unfinished").iterdir()] == [f"{cell.key}.zip"]
    assert not list((archive / RUNS).iterdir())

    client = use("second")
    assert main(["import", str(archive)]) == 0
    assert "1 unfinished cells to resume" in capsys.readouterr().out
    assert main(["status", str(experiment_file)]) == 0
    status = capsys.readouterr().out
    assert "unfinished where it trained (checkpoint at iteration 2)" in status
    assert "came from an archive" not in status  # none of the finished runs did
    executor = LocalExecutor(1)
    try:
        assert run_sweep(sweep, executor)["finished"] == 1
    finally:
        executor.shutdown()
    [run] = cell_runs(client).values()
    assert run.data.tags["resumed_from_iteration"] == "2"
    resumed = histories(client, run.info.run_id)["return_mean"]

    use("straight")
    straight_id = runs_train.train(cell.config, None, SWEEP_EXPERIMENT)
    straight = histories(open_store_at(stores["straight"]), straight_id)["return_mean"]
    assert [(step, value) for step, value, _ in resumed] == [(s, v) for s, v, _ in straight]

    # Archived again from where it finished: the finished run replaces the snapshot.
    use("second")
    assert main(["archive", str(experiment_file), "--out", str(archive), "--unfinished"]) == 0
    assert [p.name for p in (archive / RUNS).iterdir()] == [f"{cell.key}.zip"]
    assert not list((archive / "unfinished").iterdir())


def open_store_at(results: Path) -> MlflowClient:
    return MlflowClient(f"sqlite:///{results / 'mlflow.db'}")
