"""A new local store in milliseconds: a copy of an empty MLflow schema made once per machine.

MLflow makes the schema of a fresh sqlite file by running every one of its migrations, about
5 s of CPU for each new store. Every new store gets the same tables, so the first one made
with an MLflow version is kept as a template (the schema alone: no experiment, no run) under
``$XDG_CACHE_HOME/swarmcomm`` (``~/.cache/swarmcomm``), and each later new store is a copy of
it. MLflow then only adds its default experiment, with the new store's own artifact location,
as it does in a migrated file.

Anything that stops the template (an unwritable cache, another MLflow's internals) leaves the
new file to MLflow, which migrates it as before: slower, never different.
"""

import contextlib
import os
import shutil
import sqlite3
import uuid
from pathlib import Path

import mlflow


def cache_dir() -> Path | None:
    """This user's cache folder for swarmcomm (``$XDG_CACHE_HOME/swarmcomm``); None for a user
    without a home (a container's ``--user`` unknown to it), never a folder under the cwd."""
    cache = Path(os.environ.get("XDG_CACHE_HOME") or "~/.cache").expanduser()
    return cache / "swarmcomm" if cache.is_absolute() else None


def template_path() -> Path | None:
    """The empty schema of this MLflow version (one file per version, as schemas change); None
    where there is no cache folder."""
    cache = cache_dir()
    return cache / f"mlflow-{mlflow.__version__}-empty.db" if cache else None


def give_schema(db: Path) -> bool:
    """Make the missing (or empty) sqlite file ``db`` a copy of the empty schema; False (``db``
    left as it was, for MLflow to migrate) when there is no template to copy.

    Callers hold the store's lock (`swarmcomm.runs.tracking.store_lock`); the copy still goes
    in under a temporary name and is linked into place only where no file is, so a store is
    never overwritten.
    """
    if db.exists() and db.stat().st_size > 0:
        return False
    template = template_path()
    if template is None:
        return False
    try:
        if not _holds_a_schema(template):  # none yet, or a damaged one
            _make_template(template)
        with _temporary_beside(db) as copy:
            shutil.copyfile(template, copy)
            db.unlink(missing_ok=True)  # an empty file, e.g. a touched path
            os.link(copy, db)
    except Exception:  # noqa: BLE001 - sqlalchemy's, alembic's or the file system's: MLflow migrates
        return False
    return True


def _holds_a_schema(path: Path) -> bool:
    """Whether the sqlite file ``path`` exists and records the version of its schema."""
    if not path.exists():
        return False
    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as connection:
            return (
                connection.execute("SELECT version_num FROM alembic_version").fetchone() is not None
            )
    except sqlite3.Error:
        return False


def _make_template(template: Path) -> None:
    """Migrate a fresh file to MLflow's latest schema and move it to ``template`` at once
    (several processes may make one together; the last to finish replaces an equal file)."""
    import sqlalchemy
    from mlflow.store.db import utils

    template.parent.mkdir(parents=True, exist_ok=True)
    with _temporary_beside(template) as fresh:
        engine = sqlalchemy.create_engine(f"sqlite:///{fresh}")
        try:
            utils._initialize_tables(engine)  # MLflow's own: create the tables, migrate to head
            if not utils._all_tables_exist(engine):
                raise RuntimeError("MLflow made no schema")
        finally:
            engine.dispose()
        os.replace(fresh, template)


@contextlib.contextmanager
def _temporary_beside(path: Path):
    """A new file name in ``path``'s folder (made by its first writer, so with this user's
    umask, as MLflow's own file would be), removed after unless renamed away."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}")
    try:
        yield temporary
    finally:
        temporary.unlink(missing_ok=True)
