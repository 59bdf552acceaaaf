"""The archive's files: a folder of run records (zip) and sweep invocations (JSON), written
and read here with their format checked; `writing` and `importing` move them to and from a store.

    runs/RUN_KEY.zip                 one finished run per file, named by its run key
    sweeps/NAME-INVOCATION.json      the sweep invocations those runs were trained under
    unfinished/RUN_KEY.zip           optional: cells part-way through, with their last checkpoint

(`swarmcomm.runs.archive` describes what each file holds.)
"""

import io
import json
import os
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

from swarmcomm.runs.baselines import BASELINE_KIND
from swarmcomm.runs.tracking import CHECKPOINT_DIR, LAST_CHECKPOINT

FORMAT = 1  # the newest format this version writes and reads
RUNS, SWEEPS, UNFINISHED = "runs", "sweeps", "unfinished"
ARCHIVE_LAYOUT = ((RUNS, "*.zip"), (SWEEPS, "*.json"), (UNFINISHED, "*.zip"))
FINAL_POLICY = f"{CHECKPOINT_DIR}/{LAST_CHECKPOINT}"  # where a run's final policy is read from
CHECKPOINT_ITERATION_TAG = "archived_checkpoint_iteration"  # an unfinished snapshot's checkpoint
SOURCE_RUN_ID = "source_run_id"  # tag of an imported run: its id where it trained
FIXED_TIME = (1980, 1, 1, 0, 0, 0)  # zip entry times: the same run gives the same bytes


class ArchiveError(ValueError):
    """A bad archive file or a conflict with the store; the message names the file."""


@dataclass(frozen=True)
class RunRecord:
    """One finished run, as archived."""

    key: str
    experiment: str
    run_name: str
    status: str
    start_time: int  # ms since the epoch
    end_time: int | None
    source_run_id: str  # its id in the store where it trained
    parent_invocation: str | None  # the invocation of the sweep that trained it, if any
    params: dict[str, str]
    tags: dict[str, str]
    metrics: dict[str, dict[str, list]]  # name -> {"step", "value", "timestamp"} lists
    artifacts: dict[str, bytes]  # path in the run's artifacts -> content


@dataclass(frozen=True)
class InvocationRecord:
    """One recorded sweep invocation (its parent run and ``invocation.json``)."""

    invocation: str
    name: str
    experiment: str
    status: str
    start_time: int
    end_time: int | None
    tags: dict[str, str]
    record: dict

    @property
    def file_name(self) -> str:
        return f"{self.name}-{self.invocation}.json"


def write_run_file(record: RunRecord, path: Path) -> None:
    """Write ``record`` to ``path`` (a zip file), atomically: a killed archive leaves no
    half-written file."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        _add(archive, "run.json", _dumps(_run_json(record)).encode())
        _add(archive, "metrics.json", _dumps(record.metrics).encode())
        for name, content in sorted(record.artifacts.items()):
            _add(archive, f"artifacts/{name}", content)
    _write_atomically(path, buffer.getvalue())


def write_invocation_file(record: InvocationRecord, path: Path) -> None:
    """Write the sweep invocation ``record`` to ``path`` (JSON), atomically."""
    _write_atomically(path, _dumps(_invocation_json(record)).encode())


def _run_json(record: RunRecord) -> dict:
    return {
        "format": FORMAT,
        "run_key": record.key,
        "experiment": record.experiment,
        "run_name": record.run_name,
        "status": record.status,
        "start_time": record.start_time,
        "end_time": record.end_time,
        "source_run_id": record.source_run_id,
        "parent_invocation": record.parent_invocation,
        "params": record.params,
        "tags": record.tags,
    }


def _invocation_json(record: InvocationRecord) -> dict:
    return {
        "format": FORMAT,
        "invocation": record.invocation,
        "name": record.name,
        "experiment": record.experiment,
        "status": record.status,
        "start_time": record.start_time,
        "end_time": record.end_time,
        "tags": record.tags,
        "record": record.record,
    }


def _add(archive: zipfile.ZipFile, name: str, content: bytes) -> None:
    info = zipfile.ZipInfo(name, FIXED_TIME)
    info.compress_type = zipfile.ZIP_DEFLATED
    archive.writestr(info, content, compresslevel=9)


def _dumps(obj) -> str:
    return json.dumps(obj, sort_keys=True, indent=1)


def _write_atomically(path: Path, content: bytes) -> None:
    partial = path.with_name(f".{path.name}.partial")
    partial.write_bytes(content)
    os.replace(partial, path)


# --- reading an archive ---------------------------------------------------------------------


def read_run_file(path: Path, finished: bool = True) -> RunRecord:
    """The record in a run file (a finished run's, or with ``finished=False`` an unfinished
    snapshot's); `ArchiveError` naming the file when it cannot be used."""
    try:
        with zipfile.ZipFile(path) as archive:
            damaged = archive.testzip()
            if damaged is not None:
                raise ArchiveError(f"{path}: damaged ({damaged} fails its checksum)")
            run = json.loads(archive.read("run.json"))
            _check_format(path, run)
            metrics = json.loads(archive.read("metrics.json"))
            artifacts = {
                name.removeprefix("artifacts/"): archive.read(name)
                for name in archive.namelist()
                if name.startswith("artifacts/") and not name.endswith("/")
            }
    except ArchiveError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError) as error:
        raise ArchiveError(f"{path}: not a complete run archive (truncated?): {error}") from None
    except KeyError as error:
        raise ArchiveError(f"{path}: not a run archive: {error.args[0]}") from None
    except (ValueError, UnicodeDecodeError) as error:
        raise ArchiveError(f"{path}: unreadable record: {error}") from None
    except OSError as error:
        raise ArchiveError(f"{path}: cannot be read: {error.strerror or error}") from None
    try:
        record = RunRecord(
            key=str(run["run_key"]),
            experiment=str(run["experiment"]),
            run_name=str(run["run_name"]),
            status=str(run["status"]),
            start_time=int(run["start_time"]),
            end_time=None if run["end_time"] is None else int(run["end_time"]),
            source_run_id=str(run["source_run_id"]),
            parent_invocation=run["parent_invocation"],
            params={str(k): str(v) for k, v in run["params"].items()},
            tags={str(k): str(v) for k, v in run["tags"].items()},
            metrics=_checked_metrics(metrics),
            artifacts=artifacts,
        )
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise ArchiveError(f"{path}: malformed record ({type(error).__name__}: {error})") from None
    if path.stem != record.key:
        raise ArchiveError(f"{path}: named after run key {path.stem} but holds {record.key}")
    if finished and record.status != "FINISHED":
        raise ArchiveError(f"{path}: holds a {record.status} run; {RUNS}/ holds finished ones")
    if not finished and CHECKPOINT_ITERATION_TAG not in record.tags:
        raise ArchiveError(f"{path}: not an unfinished snapshot (no checkpoint iteration)")
    if FINAL_POLICY not in artifacts and record.tags.get("kind") != BASELINE_KIND:
        raise ArchiveError(f"{path}: holds no final policy ({FINAL_POLICY})")
    return record


def _checked_metrics(metrics: dict) -> dict[str, dict[str, list]]:
    for name, history in metrics.items():
        lengths = {len(history[column]) for column in ("step", "value", "timestamp")}
        if len(lengths) != 1:
            raise ValueError(f"metric {name}: its step, value and timestamp lists differ in length")
    return metrics


def read_invocation_file(path: Path) -> InvocationRecord:
    try:
        data = json.loads(path.read_text())
        _check_format(path, data)
        return InvocationRecord(
            invocation=str(data["invocation"]),
            name=str(data["name"]),
            experiment=str(data["experiment"]),
            status=str(data["status"]),
            start_time=int(data["start_time"]),
            end_time=None if data["end_time"] is None else int(data["end_time"]),
            tags={str(k): str(v) for k, v in data["tags"].items()},
            record=dict(data["record"]),
        )
    except ArchiveError:
        raise
    except OSError as error:
        raise ArchiveError(f"{path}: cannot be read: {error.strerror or error}") from None
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError) as error:
        raise ArchiveError(f"{path}: not a complete sweep record (truncated?): {error}") from None


def _check_format(path: Path, data: dict) -> None:
    version = data.get("format") if isinstance(data, dict) else None
    if not isinstance(version, int) or version < 1:
        raise ArchiveError(f"{path}: no archive format version inside")
    if version > FORMAT:
        raise ArchiveError(
            f"{path}: written in archive format {version} by a newer swarmcomm; this one reads "
            f"format {FORMAT} (upgrade swarmcomm to import it)"
        )


@dataclass(frozen=True)
class ArchiveFiles:
    runs: list[Path]  # finished runs
    sweeps: list[Path]  # sweep invocations
    unfinished: list[Path]  # snapshots of unfinished cells


def archive_files(source: Path) -> ArchiveFiles:
    """The files of an archive folder (or a single finished run's file)."""
    source = Path(source)
    if source.is_file():
        return ArchiveFiles([source], [], [])
    if not source.is_dir():
        raise ArchiveError(f"{source}: no such archive folder")
    files = ArchiveFiles(
        *(sorted((source / name).glob(pattern)) for name, pattern in ARCHIVE_LAYOUT)
    )
    if not (files.runs or files.sweeps or files.unfinished):
        raise ArchiveError(f"{source}: no archived runs (expected {RUNS}/*.zip)")
    return files


def checkpoint_iteration(record: RunRecord) -> int:
    return int(record.tags.get(CHECKPOINT_ITERATION_TAG, "0"))
