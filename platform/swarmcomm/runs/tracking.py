"""MLflow as the record: the local store, one run per training, metrics, checkpoints, curves.

Default store: an sqlite database ``results/mlflow.db`` with artifacts under
``results/artifacts/``; any other tracking URI (e.g. an MLflow server) works the same.

A local store moves: its artifacts always live in ``artifacts/`` beside its database, and a
store opened at another path than the one it was written at (copied, mounted into a container,
unpacked on another machine) has its artifact locations pointed there as it opens
(`rebase_artifacts`).
"""

import contextlib
import csv
import fcntl
import json
import os
import sqlite3
import subprocess
import tempfile
import time
import urllib.parse
from collections.abc import Iterator
from pathlib import Path

from mlflow.entities import Metric, Param, Run, RunTag
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

import swarmcomm
from swarmcomm.learn.devices import PLACEMENT_FIELDS
from swarmcomm.runs.paths import results_dir
from swarmcomm.runs.patience import (
    PatientClient,
    is_remote,
    shorten_mlflow_retries,
)
from swarmcomm.runs.schema_template import give_schema

DEFAULT_EXPERIMENT = "swarmcomm"
CHECKPOINT_DIR = "checkpoints"
EVALUATION_PREFIX = "eval_"
"""The metrics of a finished run's evaluations (``eval_return_mean_n10``...): recorded after
training, and recorded again (a later point of the same key) when the run is evaluated again."""
LAST_CHECKPOINT = "last.pt"


def default_tracking_uri() -> str:
    """The local sqlite store, ``results/mlflow.db``."""
    return sqlite_uri(results_dir() / "mlflow.db")


def sqlite_uri(db: Path) -> str:
    """The tracking URI of the sqlite store in the file ``db``; a generous busy timeout lets
    many workers write at once."""
    return f"sqlite:///{db.expanduser().resolve()}?timeout=60"


def open_store(tracking_uri: str | None = None) -> MlflowClient:
    """A client on the tracking store; the local sqlite store is created when missing.

    Any number of processes may open a new sqlite store at once: they take turns (`store_lock`),
    so one creates its schema and the others find it made. Every call of a client on a remote
    store (an MLflow server, a database) waits out an outage of it (`swarmcomm.runs.patience`;
    the commands check such a URI answers when they start).
    """
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    # Reading a small record or checkpoint needs no progress bar on stderr.
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    # nor a "View run at" line for every run a tracking server ends.
    os.environ.setdefault("MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT", "true")
    uri = tracking_uri or default_tracking_uri()
    path = sqlite_path(uri)
    if path is not None:
        check_writable(path)
        with store_lock(path):
            give_schema(path)  # a new store: a copy of the empty schema, not 5 s of migrations
            client = _open_sqlite(uri, path)
            rebase_artifacts(path)
            return client
    if is_remote(uri):
        shorten_mlflow_retries()
    try:
        return (PatientClient if is_remote(uri) else MlflowClient)(tracking_uri=uri)
    except MlflowException as error:  # e.g. an unknown scheme: a user's typo, not a crash
        reason = error.message.strip().split(". ")[0]
        if "unsupported URI" in reason:
            reason = "unsupported scheme (use sqlite:///PATH, http(s)://HOST:PORT or postgresql://)"
        raise ValueError(f"tracking URI {uri!r} cannot be used: {reason}") from None


def check_writable(db: Path) -> None:
    """Make the folder of the sqlite store ``db``, or say in one line why this user cannot
    write there (a root-owned folder mounted into a container run with ``--user``, say)."""
    folder = db.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(
            f"the results folder {folder} cannot be created ({error.strerror}); {_WRITABLE_HINT}"
        ) from None
    for path in (folder, db, folder / "artifacts"):
        if path.exists() and not os.access(path, os.W_OK | (os.X_OK if path.is_dir() else 0)):
            owner = path.stat().st_uid
            raise ValueError(
                f"the results {'folder' if path.is_dir() else 'store'} {path} is not writable by "
                f"user {os.getuid()} (it belongs to user {owner}); {_WRITABLE_HINT}"
            )


_WRITABLE_HINT = (
    "give this user a folder it owns (SWARMCOMM_RESULTS=DIR; in a container, mount one with "
    '-v and run with --user "$(id -u):$(id -g)"), or make it writable (chown -R)'
)


@contextlib.contextmanager
def store_lock(db: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``DB.lock`` next to the sqlite file ``db``.

    MLflow creates (migrates) a store's schema when it first opens a fresh file; two processes
    doing so at once leave it half-made. Opening under this lock makes creation one at a time.
    """
    with db.with_name(f"{db.name}.lock").open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)  # released when the file closes
        yield


def _open_sqlite(uri: str, db: Path) -> MlflowClient:
    """A client on the sqlite store ``db`` (held under `store_lock`); a store whose schema an
    earlier race left half-made gets a one-line error that says how to repair it."""
    try:
        return MlflowClient(tracking_uri=uri)
    except Exception as error:  # noqa: BLE001 - SQLAlchemy's and alembic's errors, from the schema
        reason = f"{type(error).__name__}: {str(error).strip().splitlines()[0][:200]}"
    if _recorded_runs(db) == 0:  # MLflow makes a schema only in a new file: nothing is lost
        repair = f"it holds no runs: move it aside (mv {db} {db}.broken) and run the command again"
    else:
        repair = f"back it up, then run `mlflow db upgrade sqlite:///{db}`"
    raise ValueError(f"the MLflow store {db} cannot be opened ({reason}); {repair}")


def _recorded_runs(db: Path) -> int | None:
    """How many runs the sqlite file holds (0 without a runs table); None when unreadable."""
    try:
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as connection:
            return connection.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    except sqlite3.OperationalError as error:
        return 0 if "no such table" in str(error) else None
    except sqlite3.Error:
        return None


def sqlite_path(tracking_uri: str) -> Path | None:
    """The database file of a local sqlite tracking URI; None for any other store."""
    if not tracking_uri.startswith("sqlite:///"):
        return None
    return Path(tracking_uri.removeprefix("sqlite:///").split("?")[0])


def artifact_root(db: Path) -> str:
    """Where the sqlite store ``db`` keeps its runs' artifacts: ``artifacts/`` beside it."""
    return (db.parent / "artifacts").resolve().as_uri()


def rebase_artifacts(db: Path) -> int:
    """Point the artifact locations of the sqlite store ``db`` at ``artifact_root(db)``.

    MLflow records absolute locations (``file:///results/artifacts/...``). A store written at
    another path keeps its artifacts in its own ``artifacts/`` folder, so each of its
    experiments whose location is an ``.../artifacts`` folder elsewhere, and the runs under it,
    are pointed at this one; an experiment whose old folder still exists while this store has
    none (a store opened through ``--tracking-uri`` beside artifacts it never held) is left
    as it is. Returns the number of experiments moved (0 once the store is where it was made).
    Two processes must not use one store through two different paths at once.
    """
    root = artifact_root(db)
    with contextlib.closing(sqlite3.connect(db, timeout=60)) as connection, connection:
        moved = [
            (experiment, location)
            for experiment, location in connection.execute(
                "SELECT experiment_id, artifact_location FROM experiments"
            )
            if _is_another_stores(location, root)
        ]
        for experiment, old in moved:
            connection.execute(
                "UPDATE experiments SET artifact_location = ? WHERE experiment_id = ?",
                (root, experiment),
            )
            for table, column in ARTIFACT_COLUMNS:
                connection.execute(
                    f"UPDATE {table} SET {column} = ? || substr({column}, ?)"
                    f" WHERE experiment_id = ? AND substr({column}, 1, ?) = ?",
                    (root, len(old) + 1, experiment, len(old) + 1, old + "/"),
                )
    return len(moved)


# Where MLflow 3's schema records the artifact location of a run or a logged model.
ARTIFACT_COLUMNS = (("runs", "artifact_uri"), ("logged_models", "artifact_location"))


def _is_another_stores(location: str, root: str) -> bool:
    """Whether the experiment location ``location`` is another store's ``artifacts`` folder (a
    ``file:`` URI, as `experiment_id` makes them) to move to ``root``; not for this store's
    own, for MLflow's default ``mlruns`` or for anything not local (see `rebase_artifacts`)."""
    if location == root or not location.startswith("file://"):
        return False
    if not location.endswith("/artifacts"):
        return False
    return not (_file_path(location).exists() and not _file_path(root).exists())


def _file_path(uri: str) -> Path:
    return Path(urllib.parse.unquote(urllib.parse.urlparse(uri).path))


# MLflow 3's browser opens an experiment on the view its kind names; ours are model training.
EXPERIMENT_KIND_TAG, MODEL_TRAINING = "mlflow.experimentKind", "custom_model_development"


def experiment_id(client: MlflowClient, name: str) -> str:
    """The id of experiment ``name``, created when missing (a local store's artifacts beside it).

    Its kind is set to model training, so ``platform ui`` opens it on its runs table. Several
    processes may ask at once: one creates it, the others find it.
    """
    experiment = client.get_experiment_by_name(name)
    if experiment is not None:
        if experiment.tags.get(EXPERIMENT_KIND_TAG) != MODEL_TRAINING:
            client.set_experiment_tag(experiment.experiment_id, EXPERIMENT_KIND_TAG, MODEL_TRAINING)
        return experiment.experiment_id
    db = sqlite_path(client.tracking_uri)
    location = artifact_root(db) if db is not None else None
    try:
        return client.create_experiment(
            name, artifact_location=location, tags={EXPERIMENT_KIND_TAG: MODEL_TRAINING}
        )
    except MlflowException:
        experiment = client.get_experiment_by_name(name)
        if experiment is None:  # not a lost race: a real error
            raise
        return experiment.experiment_id


def search_all(client: MlflowClient, experiment_ids: list[str], query: str = "") -> list[Run]:
    """Every run of the experiments matching ``query`` (MLflow filter syntax), page by page."""
    runs: list[Run] = []
    token = None
    while True:
        page = client.search_runs(experiment_ids, query, max_results=1000, page_token=token)
        runs.extend(page)
        token = page.token
        if not token:
            return runs


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 else "unknown"


def copy_metric_history(
    client: MlflowClient, source: str, target: str, through: int, skip_prefix: str | None = None
) -> None:
    """Log the source run's metric points of steps up to ``through`` into the target run,
    with their steps, values and timestamps (metrics named ``skip_prefix...`` left out)."""
    points = [
        point
        for name in sorted(client.get_run(source).data.metrics)
        if not (skip_prefix and name.startswith(skip_prefix))
        for point in client.get_metric_history(source, name)
        if point.step <= through
    ]
    for start in range(0, len(points), 1000):  # MLflow takes up to 1,000 metrics per batch
        client.log_batch(target, metrics=points[start : start + 1000])


class RunRecorder:
    """Writes one training run: params, tags, per-iteration metrics, artifacts."""

    def __init__(self, client: MlflowClient, run_id: str) -> None:
        self.client, self.run_id = client, run_id

    @classmethod
    def start(
        cls,
        client: MlflowClient,
        experiment: str,
        config: dict,
        run_name: str,
        tags: dict[str, str] | None = None,
    ) -> "RunRecorder":
        all_tags = {
            "task": str(config["task"]),
            "protocol": str(config["protocol"]),
            "history": str(config["history"]),
            "seed": str(config["seed"]),
            "git_commit": git_commit(),
            "swarmcomm_version": swarmcomm.__version__,
            "mlflow.runName": run_name,
            **(tags or {}),
        }
        run = client.create_run(experiment_id(client, experiment), run_name=run_name, tags=all_tags)
        recorder = cls(client, run.info.run_id)
        # Where a run trains is a tag (set when training starts), not a param: a param cannot
        # change, and a run may be resumed on another device.
        params = [Param(k, str(v)) for k, v in sorted(config.items()) if k not in PLACEMENT_FIELDS]
        for start in range(0, len(params), 100):
            client.log_batch(recorder.run_id, params=params[start : start + 100])
        recorder.log_json(config, "config.json")
        return recorder

    def log_params(self, params: dict[str, str]) -> None:
        """Params beyond the config's (the same value again is accepted: a resumed run)."""
        self.client.log_batch(self.run_id, params=[Param(k, str(v)) for k, v in params.items()])

    def log_metrics(self, metrics: dict[str, float], step: int) -> None:
        now = int(time.time() * 1000)
        batch = [Metric(k, float(v), now, step) for k, v in metrics.items()]
        self.client.log_batch(self.run_id, metrics=batch)

    def set_tags(self, tags: dict[str, str]) -> None:
        self.client.log_batch(self.run_id, tags=[RunTag(k, str(v)) for k, v in tags.items()])

    def log_json(self, obj, name: str, artifact_path: str | None = None) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / name
            path.write_text(json.dumps(obj, indent=2, sort_keys=True))
            self.client.log_artifact(self.run_id, str(path), artifact_path)

    def log_csv(self, rows: list[dict], name: str) -> None:
        if not rows:
            return
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / name
            with path.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=list(rows[0]))
                writer.writeheader()
                writer.writerows(rows)
            self.client.log_artifact(self.run_id, str(path))

    def log_checkpoint(self, state: dict, iteration: int) -> None:
        """Store ``checkpoints/iter_XXXXX.pt`` and refresh ``checkpoints/last.pt``."""
        with tempfile.TemporaryDirectory() as tmp:
            numbered = Path(tmp) / f"iter_{iteration:05d}.pt"
            import torch

            torch.save(state, numbered)
            last = Path(tmp) / LAST_CHECKPOINT
            last.write_bytes(numbered.read_bytes())
            self.client.log_artifact(self.run_id, str(numbered), CHECKPOINT_DIR)
            self.client.log_artifact(self.run_id, str(last), CHECKPOINT_DIR)

    def finish(self, status: str = "FINISHED") -> None:
        self.client.set_terminated(self.run_id, status)


def load_checkpoint(client: MlflowClient, run_id: str, name: str = LAST_CHECKPOINT) -> dict:
    """A run's checkpoint, loaded with ``weights_only=True`` onto the CPU (whatever device
    wrote it; the trainer moves it where it trains)."""
    with tempfile.TemporaryDirectory() as tmp:
        try:
            path = client.download_artifacts(run_id, f"{CHECKPOINT_DIR}/{name}", tmp)
        except Exception as error:  # MLflow raises several types for a missing artifact
            raise ValueError(f"run {run_id} has no checkpoint {CHECKPOINT_DIR}/{name}") from error
        import torch

        return torch.load(path, weights_only=True, map_location="cpu")
