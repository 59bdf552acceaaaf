"""A trained policy (mean actions), random actions or a scripted controller on any swarm size."""

import numpy as np

from swarmcomm.env import SwarmEnv
from swarmcomm.learn.backends import choose_backend
from swarmcomm.learn.config import TrainConfig
from swarmcomm.learn.models.policy import HistoryPolicy
from swarmcomm.learn.play import ControllerFactory, mean_actions, play, uniform_random
from swarmcomm.learn.scripted import SCRIPTED_CONTROLLERS, ChainController
from swarmcomm.tasks import metric_names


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

    Returns agents, return_mean, return_std (over episodes) and the task's metrics (per-step
    averages, e.g. edges and too_close, or linked and link_quality).
    """
    env = SwarmEnv(config.env_config(n_envs=episodes, n_agents=n_agents, seed=seed))
    episode = play(env, make_act(env), config.episode_steps).info["episode"]
    assert len(episode["return"]) == episodes
    row = {
        "agents": float(n_agents),
        "return_mean": float(episode["return"].mean()),
        "return_std": float(episode["return"].std()),
    }
    row.update({name: float(np.mean(episode[name])) for name in metric_names(env.task)})
    return row
