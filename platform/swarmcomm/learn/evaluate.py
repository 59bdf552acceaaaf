"""A trained policy (mean actions), random actions or a scripted controller on any swarm size."""

import numpy as np

from swarmcomm.env import SwarmEnv
from swarmcomm.learn.backends import choose_backend
from swarmcomm.learn.config import TrainConfig
from swarmcomm.learn.models.policy import HistoryPolicy
from swarmcomm.learn.play import ControllerFactory, mean_actions, uniform_random
from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS, ChainController
from swarmcomm.tasks import metric_names
from swarmcomm.tasks.measures import mean_pairwise_distance, segment_coverage

SUCCESS_WINDOW = 100  # control steps: an episode's last 10 s, where success is judged
SUCCESS_SHARE = 0.5  # an episode succeeds when its task is fulfilled in half of them


def evaluate_policy(
    policy: HistoryPolicy, config: TrainConfig, n_agents: int, episodes: int, seed: int = 12345
) -> dict[str, float]:
    """Average undiscounted return and task metrics of ``episodes`` deterministic episodes.

    The arena and every other setting stay as trained; only the number of robots changes, which
    the histogram protocols allow because their observation size does not depend on it. The
    means are computed as in training (``config.update_backend`` for this policy).
    """
    backend, _ = choose_backend(config.update_backend, policy)  # the floats it trained with
    act = mean_actions(policy, backend)
    return evaluate_controller(lambda env: act, config, n_agents, episodes, seed)


def evaluate_random(
    config: TrainConfig, n_agents: int, episodes: int, seed: int = 12345
) -> dict[str, float]:
    """The same evaluation with wheel commands drawn uniformly from [-1, 1]: the baseline."""
    act = uniform_random(seed)
    return evaluate_controller(lambda env: act, config, n_agents, episodes, seed)


def evaluate_chain(
    config: TrainConfig, n_agents: int, episodes: int, seed: int = 12345
) -> dict[str, float]:
    """The same evaluation with the scripted chain builder (link task): an upper bound."""
    return evaluate_controller(ChainController, config, n_agents, episodes, seed)


def evaluate_scripted(
    name: str, config: TrainConfig, n_agents: int, episodes: int, seed: int = 12345
) -> dict[str, float]:
    """The same evaluation with the scripted controller ``name`` (`SCRIPTED_CONTROLLERS`)."""
    controller = SCRIPTED_CONTROLLERS[name]
    if controller.task != config.task:
        raise ValueError(
            f"controller {name!r} solves task {controller.task!r}, not {config.task!r}"
        )
    return evaluate_controller(controller, config, n_agents, episodes, seed)


def evaluate_controller(
    make_act: ControllerFactory,
    config: TrainConfig,
    n_agents: int,
    episodes: int,
    seed: int = 12345,
) -> dict[str, float]:
    """One batch of ``episodes`` parallel episodes of ``config``'s task with ``n_agents`` robots.

    Returns agents, return_mean, return_std (sample std over episodes), the task's metrics
    (per-step averages, e.g. edges and too_close, or linked and link_quality) and the
    `episode_values` measures averaged over the episodes (success: the share of episodes that
    succeeded).
    """
    values = episode_values(make_act, config, n_agents, episodes, seed)
    returns = values.pop("return")
    row = {
        "agents": float(n_agents),
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std(ddof=1)) if episodes > 1 else 0.0,
    }
    row.update({name: float(v.mean()) for name, v in values.items()})
    return row


def episode_values(
    make_act: ControllerFactory,
    config: TrainConfig,
    n_agents: int,
    episodes: int,
    seed: int = 12345,
) -> dict[str, np.ndarray]:
    """Per episode ``[episodes]``: return, the task's metrics (per-step means), and over its last
    ``SUCCESS_WINDOW`` steps: ``spread`` (mean distance between robots, m), for a task with two
    points ``coverage`` (share of the segment between them within the radius of a robot), and
    for a task with a `Task.fulfilled` rule ``success`` (1 when the task is fulfilled in at
    least ``SUCCESS_SHARE`` of those steps)."""
    env = SwarmEnv(config.env_config(n_envs=episodes, n_agents=n_agents, seed=seed))
    act = make_act(env)
    steps, radius = config.episode_steps, config.radius
    window = min(SUCCESS_WINDOW, steps)
    sums: dict[str, np.ndarray] = {}

    def add(name: str, value: np.ndarray | None) -> None:
        if value is not None:
            sums[name] = sums.get(name, 0.0) + np.asarray(value, dtype=np.float64)

    obs = env.reset()
    for step in range(1, steps + 1):
        obs, _, _, info = env.step(act(obs))
        if step > steps - window:
            scene = env.scene
            add("fulfilled", env.task.fulfilled(scene, radius))
            add("spread", mean_pairwise_distance(scene.positions))
            if scene.points is not None and scene.points.shape[1] >= 2:
                add("coverage", segment_coverage(scene.positions, scene.points, radius))
    episode = info["episode"]
    assert len(episode["return"]) == episodes
    values = {"return": episode["return"].astype(np.float64)}
    values.update({name: np.asarray(episode[name]) for name in metric_names(env.task)})
    if "fulfilled" in sums:
        values["success"] = (sums.pop("fulfilled") / window >= SUCCESS_SHARE).astype(np.float64)
    values.update({name: total / window for name, total in sums.items()})
    return values
