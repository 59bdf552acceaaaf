"""A trained policy (mean actions), random actions or a scripted controller on any swarm size."""

from collections.abc import Callable

import numpy as np
import torch

from swarmcomm.env import SwarmEnv
from swarmcomm.learn.config import TrainConfig
from swarmcomm.learn.policy import HistoryPolicy
from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS, ChainController
from swarmcomm.tasks import metric_names

# observations [n_envs, n_agents, history, pair_dim] -> wheel commands [n_envs, n_agents, 2]
Controller = Callable[[np.ndarray], np.ndarray]
# a controller for an environment (scripted controllers read its global state)
ControllerFactory = Callable[[SwarmEnv], Controller]


def evaluate_policy(
    policy: HistoryPolicy, config: TrainConfig, n_agents: int, episodes: int, seed: int = 12345
) -> dict[str, float]:
    """Average undiscounted return and task metrics of ``episodes`` deterministic episodes.

    The arena and every other setting stay as trained; only the number of robots changes, which
    the histogram protocols allow because their observation size does not depend on it.
    """

    def mean_action(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return policy.mean_action(torch.from_numpy(obs)).numpy()

    return evaluate_controller(lambda env: mean_action, config, n_agents, episodes, seed)


def evaluate_random(
    config: TrainConfig, n_agents: int, episodes: int, seed: int = 12345
) -> dict[str, float]:
    """The same evaluation with wheel commands drawn uniformly from [-1, 1]: the baseline."""
    rng = np.random.default_rng(seed)

    def random_action(obs: np.ndarray) -> np.ndarray:
        return rng.uniform(-1.0, 1.0, size=(*obs.shape[:2], 2)).astype(np.float32)

    return evaluate_controller(lambda env: random_action, config, n_agents, episodes, seed)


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

    Returns agents, return_mean, return_std (over episodes) and the task's metrics (per-step
    averages, e.g. edges and too_close, or linked and link_quality).
    """
    env = SwarmEnv(config.env_config(n_envs=episodes, n_agents=n_agents, seed=seed))
    act = make_act(env)
    obs = env.reset()
    for _ in range(config.episode_steps):
        obs, _, done, info = env.step(act(obs))
    assert done.all()
    episode = info["episode"]
    row = {
        "agents": float(n_agents),
        "return_mean": float(episode["return"].mean()),
        "return_std": float(episode["return"].std()),
    }
    row.update({name: float(np.mean(episode[name])) for name in metric_names(env.task)})
    return row
