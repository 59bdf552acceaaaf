"""One run as a reader sees it: its config and tags, its JSON artifacts, its checkpoints.

A run without the artifact asked for is an ordinary state here (a run still training, one
imported from an archive, one never evaluated): the readers say so with None or an empty list.
"""

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from swarmcomm.runs.tracking import CHECKPOINT_DIR, LAST_CHECKPOINT, load_checkpoint

# What MLflow raises for an artifact that is not there: an MlflowException, or from a local
# folder FileNotFoundError and from a server requests' HTTPError (both OSError).
MISSING_ARTIFACT = (MlflowException, OSError)


@dataclass(frozen=True)
class RunDetails:
    run_id: str
    params: dict[str, str]  # the resolved config, every field as text
    tags: dict[str, str]  # sweep, variant, run key, where it trained, where it came from


def run_details(client: MlflowClient, run_id: str) -> RunDetails:
    run = client.get_run(run_id)
    return RunDetails(run_id, dict(run.data.params), dict(run.data.tags))


def artifact_json(client: MlflowClient, run_id: str, name: str) -> dict | None:
    """The run's JSON artifact ``name`` (e.g. ``evaluation.json``), or None when it has none."""
    with tempfile.TemporaryDirectory() as tmp:
        try:
            path = client.download_artifacts(run_id, name, tmp)
        except MISSING_ARTIFACT:
            return None
        return json.loads(Path(path).read_text())


def checkpoint_names(client: MlflowClient, run_id: str) -> list[str]:
    """The run's checkpoint files, newest first (``last.pt`` on top); [] before the first."""
    try:
        files = client.list_artifacts(run_id, CHECKPOINT_DIR)
    except MISSING_ARTIFACT:
        return []
    names = sorted((Path(f.path).name for f in files), reverse=True)
    return sorted(names, key=lambda n: n != LAST_CHECKPOINT)


def checkpoint_policy(client: MlflowClient, run_id: str, name: str = LAST_CHECKPOINT):
    """``(TrainConfig, HistoryPolicy)`` of the run's checkpoint ``name`` (ValueError if none)."""
    from swarmcomm.learn import load_policy

    return load_policy(load_checkpoint(client, run_id, name))
