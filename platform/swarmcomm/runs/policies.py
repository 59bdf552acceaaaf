"""Trained policies as small files: exported from a run, loaded without the store.

A policy file (``.pt``, loadable with ``torch.load(path, weights_only=True)``) holds the run's
resolved config, the policy's parameters and buffers, and where it came from; a JSON file next
to it (same name, ``.json``) says the same in words plus the run's final numbers, so a reader
knows what they are about to evaluate or watch. Value networks and optimizer state stay in the
store: they are for training, not for using a policy.
"""

import json
from pathlib import Path

import torch

from swarmcomm.learn import TrainConfig, load_policy
from swarmcomm.learn.models.policy import HistoryPolicy
from swarmcomm.runs.tracking import load_checkpoint, open_store
from swarmcomm.tasks import get_task, metric_names


def export_policy(run_id: str, out: Path, tracking_uri: str | None = None) -> Path:
    """Write the run's final policy to ``out`` (``.pt``) and its description to ``.json``."""
    client = open_store(tracking_uri)
    state = load_checkpoint(client, run_id)
    run = client.get_run(run_id)
    metrics = run.data.metrics
    final_names = ("return_mean", *metric_names(get_task(state["config"]["task"])))
    description = {
        "run_id": run_id,
        "git_commit": run.data.tags.get("git_commit", ""),
        "iteration": int(state["iteration"]),
        "env_steps": int(state["env_steps"]),
        "final": {name: metrics[name] for name in final_names if name in metrics},
        "evaluation": {k: v for k, v in metrics.items() if k.startswith("eval_")},
        "config": state["config"],
    }
    out = Path(out).with_suffix(".pt")
    out.parent.mkdir(parents=True, exist_ok=True)
    policy_state = {
        "config": state["config"],
        "policy": state["policy"],
        "iteration": state["iteration"],
        "env_steps": state["env_steps"],
        "run_id": run_id,
    }
    torch.save(policy_state, out)
    out.with_suffix(".json").write_text(json.dumps(description, indent=2, sort_keys=True) + "\n")
    return out


def load_policy_file(path: Path) -> tuple[TrainConfig, HistoryPolicy]:
    """The config and policy of a policy file (or of a full training checkpoint)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no policy file at {path}")
    state = torch.load(path, weights_only=True, map_location="cpu")
    if not isinstance(state, dict) or "policy" not in state or "config" not in state:
        raise ValueError(f"{path} is not a swarmcomm policy file (no config and policy inside)")
    return load_policy(state)
