"""The local sqlite store: safe to create from many processes at once, and a damaged one
reported in one line, never with a traceback."""

import sqlite3
import subprocess
import sys

import pytest

from swarmcomm.runs.tracking import open_store

OPEN = (
    "import sys; from swarmcomm.runs.tracking import open_store; "
    "open_store(sys.argv[1]).search_experiments(); print('opened')"
)


def test_many_processes_create_one_store_at_once(tmp_path):
    """Four processes opening a new store together (a sweep in two terminals, its workers):
    one creates the schema, the others wait for it and find it made."""
    uri = f"sqlite:///{tmp_path / 'results' / 'mlflow.db'}"
    starts = [
        subprocess.Popen(
            [sys.executable, "-c", OPEN, uri],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(4)
    ]
    results = [p.communicate(timeout=300) for p in starts]
    for process, (out, err) in zip(starts, results, strict=True):
        assert process.returncode == 0 and out.strip() == "opened", err[-2000:]
        assert "Traceback" not in err
    assert open_store(uri).search_experiments()  # whole, and usable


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
