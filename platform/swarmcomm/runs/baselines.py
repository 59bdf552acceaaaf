"""Reference controllers' evaluations as runs of their own: uniformly random wheel commands and
the scripted controllers, on a task's arena, for a swarm size, number of episodes and seed.

A report reads what random commands score (the "forms edges" claim, the swarm-size tables, the
link task's bounds) from the store, like every trained run's numbers, so the archive carries
them and a fresh clone on another CPU regenerates the same report instead of re-simulating.
A baseline run (experiment ``baselines``, tag ``kind = baseline``) holds per-episode values as
metric histories whose step is the episode's index; its run key hashes the arena's config and
the evaluation's settings, so it is recorded once and found again.
"""

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from mlflow.entities import Metric, Param
from mlflow.tracking import MlflowClient

from swarmcomm.learn import TrainConfig
from swarmcomm.learn.evaluate import episode_values
from swarmcomm.learn.play import uniform_random
from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS
from swarmcomm.runs.tracking import experiment_id, search_all

BASELINE_EXPERIMENT = "baselines"
BASELINE_KIND = "baseline"
RANDOM = "random"
METRICS_PER_BATCH = 1000  # MLflow's limit for one log_batch


@dataclass(frozen=True)
class Baseline:
    """A reference controller's evaluation: ``controller`` is ``"random"`` (wheel commands
    uniform in [-1, 1]) or a scripted controller's name; ``episodes`` parallel episodes with
    ``n_agents`` robots, placements from ``seed``."""

    controller: str
    n_agents: int
    episodes: int
    seed: int


def baseline_key(config: TrainConfig, baseline: Baseline) -> str:
    """16 hex digits: the arena's settings (the environment config but its batch and seed)
    and the evaluation's."""
    arena = asdict(config.env_config(n_agents=baseline.n_agents))
    for name in ("n_envs", "seed", "n_agents"):
        arena.pop(name)
    what = {"arena": arena, **asdict(baseline)}
    canonical = json.dumps(what, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def controller_factory(baseline: Baseline) -> Callable:
    if baseline.controller == RANDOM:
        act = uniform_random(baseline.seed)
        return lambda env: act
    if baseline.controller not in SCRIPTED_CONTROLLERS:
        known = ", ".join([RANDOM, *SCRIPTED_CONTROLLERS])
        raise ValueError(f"unknown controller {baseline.controller!r}; known: {known}")
    return SCRIPTED_CONTROLLERS[baseline.controller]


def baseline_episodes(
    client: MlflowClient,
    config: TrainConfig,
    baseline: Baseline,
    log: Callable[[str], None] = lambda line: None,
) -> dict[str, np.ndarray]:
    """The baseline's per-episode values (`swarmcomm.learn.evaluate.episode_values`), read from
    its run in the store, or evaluated now and recorded as one."""
    values = recorded_baseline(client, config, baseline)
    if values is not None:
        return values
    log(
        f"  evaluating {baseline.controller} commands on {config.task} ({baseline.n_agents} robots)"
    )
    values = episode_values(
        controller_factory(baseline), config, baseline.n_agents, baseline.episodes, baseline.seed
    )
    _record(client, config, baseline, baseline_key(config, baseline), values)
    return values


def recorded_baseline(
    client: MlflowClient, config: TrainConfig, baseline: Baseline
) -> dict[str, np.ndarray] | None:
    """The baseline's per-episode values as its run in the store holds them; None without one."""
    key = baseline_key(config, baseline)
    found = search_all(
        client,
        [experiment_id(client, BASELINE_EXPERIMENT)],
        f"tags.run_key = '{key}' and attributes.status = 'FINISHED'",
    )
    return _read(client, found[0].info.run_id) if found else None


def baseline_row(values: dict[str, np.ndarray], n_agents: int) -> dict[str, float]:
    """The means over episodes (and the return's sample std), as an evaluation row."""
    returns = values["return"]
    row = {
        "agents": float(n_agents),
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std(ddof=1)) if len(returns) > 1 else 0.0,
    }
    row.update({name: float(v.mean()) for name, v in values.items() if name != "return"})
    return row


def _record(
    client: MlflowClient,
    config: TrainConfig,
    baseline: Baseline,
    key: str,
    values: dict[str, np.ndarray],
) -> str:
    tags = {
        "kind": BASELINE_KIND,
        "run_key": key,
        "controller": baseline.controller,
        "task": config.task,
    }
    name = f"{baseline.controller}-{config.task}-n{baseline.n_agents}"
    run = client.create_run(experiment_id(client, BASELINE_EXPERIMENT), tags=tags, run_name=name)
    run_id = run.info.run_id
    arena = config.env_config(n_agents=baseline.n_agents)
    params = {f"env.{k}": str(v) for k, v in asdict(arena).items()}
    params.update({k: str(v) for k, v in asdict(baseline).items()})
    params.pop("env.n_envs"), params.pop("env.seed"), params.pop("env.n_agents")
    now = int(time.time() * 1000)
    points = [
        Metric(name, float(value), now, step)
        for name, episode in values.items()
        for step, value in enumerate(episode)
    ]
    client.log_batch(run_id, params=[Param(k, v) for k, v in sorted(params.items())])
    for start in range(0, len(points), METRICS_PER_BATCH):
        client.log_batch(run_id, metrics=points[start : start + METRICS_PER_BATCH])
    client.set_terminated(run_id, "FINISHED")
    return run_id


def _read(client: MlflowClient, run_id: str) -> dict[str, np.ndarray]:
    run = client.get_run(run_id)
    values = {}
    for name in run.data.metrics:
        history = sorted(client.get_metric_history(run_id, name), key=lambda m: m.step)
        values[name] = np.array([m.value for m in history], dtype=np.float64)
    return values


def baseline_run_ids(client: MlflowClient) -> list[str]:
    """Every finished baseline run of the store (what `platform archive` carries)."""
    runs = search_all(
        client, [experiment_id(client, BASELINE_EXPERIMENT)], "attributes.status = 'FINISHED'"
    )
    return [run.info.run_id for run in runs]
