"""Runs as portable records: finished runs written to files, and recreated in any MLflow store.

The package: `files` (the files and their format), `writing` (store -> archive), `importing`
(archive -> store). An archive is a folder::

    runs/RUN_KEY.zip                 one finished run per file, named by its run key
    sweeps/NAME-INVOCATION.json      the sweep invocations those runs were trained under
    unfinished/RUN_KEY.zip           optional: cells part-way through, with their last checkpoint

A run file is a zip archive (deflate) of

- ``run.json``: the format version, run key, experiment, run name, status, start and end time
  (ms since the epoch), the run id it had where it trained, the invocation of the sweep that
  trained it, its params and tags;
- ``metrics.json``: every metric's full history, ``{name: {"step": [...], "value": [...],
  "timestamp": [...]}}`` (values as JSON numbers, ``NaN`` as Python's json writes it);
- ``artifacts/``: the run's artifacts (config, curve, evaluation tables), but for its
  checkpoints, of which only the final policy is kept, as ``artifacts/checkpoints/last.pt``
  (config, iteration, env_steps and the policy's parameters: what evaluating, exporting and
  replaying a run read; the value network and optimizer state stay where the run trained).

An unfinished file is the same record of a cell that has not finished, holding its whole last
checkpoint (value network, optimizer and random states too) instead of the policy alone:
imported, it is a KILLED run that the next sweep resumes from that checkpoint, so a cell cut off
when a machine goes away continues on another. It is rewritten as the cell progresses and
removed once the cell's finished run is archived.

An archive grows by adding files; a file in ``runs/`` or ``sweeps/`` is never rewritten, but
that a run file gains what its run recorded after it was archived (the metrics and artifacts of
an evaluation), everything it held staying as it was; importing it again adds those to a run
imported from the file before.
Importing creates each run as a FINISHED run with the same run key, params, tags (plus
``imported_from`` and ``source_run_id``), histories, times and artifacts, and each invocation as
a sweep run, unless the store holds it already: importing twice changes nothing. Every file is
read and checked against the store before anything is written, so a bad archive changes nothing.

Built on MLflow's public client API only (``log_batch``, ``log_artifacts``), so any store works:
the local sqlite default, a tracking server, PostgreSQL behind one.
"""

from swarmcomm.runs.archive.files import (
    FORMAT,
    RUNS,
    SWEEPS,
    UNFINISHED,
    ArchiveError,
    ArchiveFiles,
    InvocationRecord,
    RunRecord,
    archive_files,
    read_invocation_file,
    read_run_file,
    write_run_file,
)
from swarmcomm.runs.archive.importing import ImportReport, import_archive
from swarmcomm.runs.archive.writing import (
    ArchiveReport,
    archive_runs,
    archive_sweeps,
    read_invocation,
    read_run,
)

__all__ = [
    "FORMAT",
    "RUNS",
    "SWEEPS",
    "UNFINISHED",
    "ArchiveError",
    "ArchiveFiles",
    "ArchiveReport",
    "ImportReport",
    "InvocationRecord",
    "RunRecord",
    "archive_files",
    "archive_runs",
    "archive_sweeps",
    "import_archive",
    "read_invocation",
    "read_invocation_file",
    "read_run",
    "read_run_file",
    "write_run_file",
]
