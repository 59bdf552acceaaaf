"""Run a trained policy (mean actions) on other swarm sizes."""

import numpy as np
import torch

from swarmcomm.env import SwarmEnv
from swarmcomm.learn.config import TrainConfig
from swarmcomm.learn.policy import HistoryPolicy


def evaluate_policy(
    policy: HistoryPolicy, config: TrainConfig, n_agents: int, episodes: int, seed: int = 12345
) -> dict[str, float]:
    """Average undiscounted return and task metrics of ``episodes`` deterministic episodes.

    The arena and every other setting stay as trained; only the number of robots changes, which
    the histogram protocols allow because their observation size does not depend on it.
    """
    env = SwarmEnv(config.env_config(n_envs=episodes, n_agents=n_agents, seed=seed))
    obs = env.reset()
    for _ in range(config.episode_steps):
        with torch.no_grad():
            action = policy.mean_action(torch.from_numpy(obs)).numpy()
        obs, _, done, info = env.step(action)
    assert done.all()
    episode = info["episode"]
    row = {
        "agents": float(n_agents),
        "return_mean": float(episode["return"].mean()),
        "return_std": float(episode["return"].std()),
    }
    row.update({name: float(np.mean(episode[name])) for name in env.task.metric_names})
    return row
