"""The local sqlite store: safe to create from many processes at once, a damaged one
reported in one line, never with a traceback, and a store that moves keeps its artifacts."""

import os
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from swarmcomm.runs.schema_template import give_schema, template_path
from swarmcomm.runs.tracking import experiment_id, open_store, sqlite_uri

OPEN = (
    "import sys; from swarmcomm.runs.tracking import open_store; "
    "open_store(sys.argv[1]).search_experiments(); print('opened')"
)


def test_many_processes_create_one_store_at_once(tmp_path):
    """Four processes opening a new store together (a sweep in two terminals, its workers), on
    a machine without the empty schema's template yet: one creates the template and the store,
    the others wait for it and find it made."""
    uri = f"sqlite:///{tmp_path / 'results' / 'mlflow.db'}"
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    starts = [
        subprocess.Popen(
            [sys.executable, "-c", OPEN, uri],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for _ in range(4)
    ]
    results = [p.communicate(timeout=300) for p in starts]
    for process, (out, err) in zip(starts, results, strict=True):
        assert process.returncode == 0 and out.strip() == "opened", err[-2000:]
        assert "Traceback" not in err
    assert open_store(uri).search_experiments()  # whole, and usable
    assert (tmp_path / "cache" / "swarmcomm").is_dir()


def columns(db: Path) -> dict[str, list[tuple]]:
    """Every table of the sqlite file ``db`` with its columns (name, type, not null, default,
    key), and the schema version MLflow records."""
    with sqlite3.connect(db) as connection:
        tables = [row[0] for row in connection.execute("SELECT name FROM sqlite_master")]
        found = {
            table: [tuple(row[1:]) for row in connection.execute(f"PRAGMA table_info('{table}')")]
            for table in tables
        }
        found["version"] = connection.execute("SELECT * FROM alembic_version").fetchall()
    return found


def test_a_new_store_is_a_copy_of_the_empty_schema_as_mlflow_would_have_made_it(
    tmp_path, monkeypatch
):
    """MLflow migrates a fresh file for about 5 s; a new store copies the schema it made once
    (`schema_template`) and is the store MLflow would have made: same tables, columns and
    schema version, its default experiment of its own, a file as the user's umask makes it."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    first = tmp_path / "first" / "mlflow.db"
    open_store(sqlite_uri(first))
    template = template_path()
    assert template.is_relative_to(tmp_path / "cache")
    with sqlite3.connect(template) as connection:  # a mark: which stores are copies of it
        assert connection.execute("SELECT COUNT(*) FROM experiments").fetchone() == (0,)
        connection.execute("CREATE TABLE copied_from_the_template (x INTEGER)")
    second = tmp_path / "second" / "mlflow.db"
    client = open_store(sqlite_uri(second))
    assert "copied_from_the_template" in columns(second)
    run = client.create_run(experiment_id(client, "kept"), run_name="first run")
    client.log_metric(run.info.run_id, "return_mean", 1.5, step=0)
    assert client.get_metric_history(run.info.run_id, "return_mean")[0].value == 1.5
    (default,) = [e for e in client.search_experiments() if e.experiment_id == "0"]
    assert default.name == "Default"
    umask = os.umask(0)
    os.umask(umask)
    assert second.stat().st_mode & 0o777 == 0o666 & ~umask

    template.write_bytes(b"a damaged template")  # made again, not copied
    third = tmp_path / "third" / "mlflow.db"
    open_store(sqlite_uri(third)).search_experiments()
    assert columns(template)["version"] == columns(first)["version"]

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "a-file"))  # no cache can be made there
    (tmp_path / "a-file").write_text("")
    migrated = tmp_path / "migrated" / "mlflow.db"
    open_store(sqlite_uri(migrated))  # MLflow migrates it, as without a template
    assert columns(migrated) == columns(first)
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", "relative")  # no home: nothing made under the working directory
    monkeypatch.chdir(tmp_path)
    assert template_path() is None
    assert not give_schema(tmp_path / "homeless" / "mlflow.db")
    assert not (tmp_path / "relative").exists()
    assert columns(first) == {
        k: v for k, v in columns(second).items() if k != "copied_from_the_template"
    }


@pytest.mark.parametrize("with_a_run", [False, True], ids=["empty", "holding-a-run"])
def test_a_half_made_store_gets_a_one_line_error_and_keeps_its_runs(
    tmp_path, monkeypatch, with_a_run
):
    """A store an earlier race broke (schema half-migrated, a batch migration's leftover table)."""
    db = tmp_path / "results" / "mlflow.db"
    client = open_store(f"sqlite:///{db}")
    if with_a_run:
        client.create_run(client.create_experiment("kept"), run_name="precious")
    with sqlite3.connect(db) as connection:
        connection.execute("UPDATE alembic_version SET version_num = 'c3d9e7f1a2b4'")
        connection.execute("DROP TABLE jobs")
        connection.execute("CREATE TABLE _alembic_tmp_experiments (x INTEGER)")
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    # A new process (this one has the healthy store's engine cached).
    result = subprocess.run(
        [sys.executable, "-m", "swarmcomm.cli", "status", "smoke"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if " INFO " not in line]
    assert len(errors) == 1, result.stderr[-3000:]
    assert errors[0].startswith(f"platform status: error: the MLflow store {db} cannot be opened")
    if with_a_run:
        assert errors[0].endswith(f"back it up, then run `mlflow db upgrade sqlite:///{db}`")
    else:
        assert errors[0].endswith(f"move it aside (mv {db} {db}.broken) and run the command again")
    with sqlite3.connect(db) as connection:
        names = [row[0] for row in connection.execute("SELECT name FROM runs")]
    assert names == (["precious"] if with_a_run else [])


def platform(*args: str, results: Path) -> subprocess.CompletedProcess:
    """``platform ARGS`` in a new process (MLflow caches each run's artifact location per
    process) on the store ``results``."""
    env = {**os.environ, "SWARMCOMM_RESULTS": str(results)}
    command = [sys.executable, "-m", "swarmcomm.cli", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)


def test_a_moved_store_keeps_its_artifacts(tmp_path, monkeypatch):
    """Train, move the results folder (as a copy to another machine or a mount into a
    container does), and its runs' checkpoints still export and replay from the new place."""
    from streamlit.testing.v1 import AppTest

    from swarmcomm.runs.policies import load_policy_file

    written = tmp_path / "written" / "results"
    trained = platform("sweep", "smoke", "--seeds", "1", "--workers", "2", results=written)
    assert trained.returncode == 0, trained.stderr[-3000:]
    moved = tmp_path / "elsewhere" / "results"
    moved.parent.mkdir()
    shutil.move(written, moved)

    monkeypatch.setenv("SWARMCOMM_RESULTS", str(moved))
    client = open_store()
    runs = client.search_runs([experiment_id(client, "sweeps")])
    [run_id, _] = [r.info.run_id for r in runs if "run_key" in r.data.tags]  # not the sweep's
    out = tmp_path / "policy.pt"
    exported = platform("export-policy", run_id, "--out", str(out), results=moved)
    assert exported.returncode == 0, exported.stderr[-3000:]
    assert load_policy_file(out)[0].task == "edge"
    uri = client.get_run(run_id).info.artifact_uri
    assert uri.startswith(moved.resolve().as_uri() + "/artifacts/")

    app = Path(__file__).resolve().parents[2] / "dashboards" / "app.py"
    at = AppTest.from_file(str(app), default_timeout=180)
    at.run()
    at.switch_page("views/replay.py").run()
    assert not at.exception, [e.message for e in at.exception]
    assert at.get("imgs") or at.get("image"), [i.value for i in at.info]
    assert "last.pt" in at.selectbox[2].options


WRITE_NOTE = (
    "import sys; from swarmcomm.runs.tracking import open_store; "
    "open_store(sys.argv[1]).log_text(sys.argv[2], 'copy', 'note.txt')"
)


def test_a_copied_store_writes_its_own_artifacts(tmp_path):
    """A copy beside the original points at its own artifacts, so a run resumed in the copy
    never writes into the original; a store opened beside artifacts it never had is left be."""
    original = tmp_path / "a" / "mlflow.db"
    client = open_store(f"sqlite:///{original}")
    run_id = client.create_run(experiment_id(client, "kept")).info.run_id
    client.log_text(run_id, "original", "note.txt")
    shutil.copytree(original.parent, tmp_path / "b")

    copy = f"sqlite:///{tmp_path / 'b' / 'mlflow.db'}"
    subprocess.run([sys.executable, "-c", WRITE_NOTE, copy, run_id], check=True, timeout=300)
    [in_original] = (tmp_path / "a" / "artifacts").rglob("note.txt")
    [in_copy] = (tmp_path / "b" / "artifacts").rglob("note.txt")
    assert (in_original.read_text(), in_copy.read_text()) == ("original", "copy")

    # Only the database copied (no artifacts folder beside it): the original's are kept.
    lone = tmp_path / "c" / "mlflow.db"
    lone.parent.mkdir()
    shutil.copy(original, lone)
    artifact_uri = open_store(f"sqlite:///{lone}").get_run(run_id).info.artifact_uri
    assert artifact_uri.startswith((tmp_path / "a").resolve().as_uri())


def test_a_results_folder_that_cannot_be_made_gets_a_one_line_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    result = platform("status", "smoke", results=blocker / "results")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"platform status: error: the results folder {blocker / 'results'} cannot be created "
        "(Not a directory); give this user a folder it owns (SWARMCOMM_RESULTS=DIR; in a "
        'container, mount one with -v and run with --user "$(id -u):$(id -g)"), or make it '
        "writable (chown -R)"
    ]


def test_a_results_folder_owned_by_another_user_gets_a_one_line_error(tmp_path):
    """As a container run with ``--user`` meets a root-owned mounted folder."""
    results = tmp_path / "results"
    results.mkdir()
    open_store(f"sqlite:///{results / 'mlflow.db'}")  # a store someone else made
    env = {**os.environ, "SWARMCOMM_RESULTS": str(results)}
    command = [sys.executable, "-m", "swarmcomm.cli", "status", "smoke"]
    if os.getuid() == 0:  # root writes anywhere: ask as another user
        if not _usable_by_nobody():
            pytest.skip("this interpreter cannot be run by user nobody")
        kwargs = {"user": 65534, "group": 65534, "extra_groups": []}
        env["HOME"] = str(tmp_path)
    else:
        results.chmod(0o555)
        kwargs = {}
    try:
        result = subprocess.run(
            command, capture_output=True, text=True, timeout=300, env=env, **kwargs
        )
    finally:
        results.chmod(0o755)
    assert result.returncode == 2, result.stderr[-2000:]
    [line] = result.stderr.strip().splitlines()
    assert line.startswith(f"platform status: error: the results folder {results} is not writable")


def _usable_by_nobody() -> bool:
    probe = [sys.executable, "-c", "import swarmcomm"]
    try:
        done = subprocess.run(probe, user=65534, group=65534, extra_groups=[], capture_output=True)
    except OSError:
        return False
    return done.returncode == 0
