"""Playing episodes: a controller drives every robot of a batched environment.

A controller maps observations ``[n_envs, n_agents, history, pair_dim]`` to wheel commands
``[n_envs, n_agents, 2]``: a policy's mean actions, random commands or a scripted controller.
`play` runs one for a number of control steps and returns the rewards and, if asked, frames of
the first arena; ``platform demo``, ``platform evaluate`` and the dashboard's Replay use it.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swarmcomm.env import SwarmEnv

# observations [n_envs, n_agents, history, pair_dim] -> wheel commands [n_envs, n_agents, 2]
Controller = Callable[[np.ndarray], np.ndarray]
# a controller for an environment (scripted controllers read its global state)
ControllerFactory = Callable[[SwarmEnv], Controller]


@dataclass
class Episode:
    """What `play` saw. ``rewards`` ``[steps, n_envs]`` (the global reward of each arena per
    control step); ``frames``: RGB ``[size, size, 3]`` uint8 of arena 0, the first before any
    step; ``info``: the last step's info (with ``"episode"`` once the episodes ended)."""

    rewards: np.ndarray
    frames: list[np.ndarray]
    info: dict


def play(
    env: SwarmEnv, act: Controller, steps: int, render_every: int = 0, size: int = 360
) -> Episode:
    """Reset ``env`` and apply ``act`` for ``steps`` control steps (0.1 s each).

    With ``render_every`` k > 0, arena 0 is drawn at the start and after every k-th step. Make
    ``env`` with ``auto_reset=False`` to end on an episode's last state rather than on the next
    episode's placement (then ``steps`` must not exceed the episode length).
    """
    obs = env.reset()
    frames = [env.render(size=size)] if render_every else []
    rewards, info = [], {}
    for step in range(1, steps + 1):
        obs, reward, _, info = env.step(act(obs))
        rewards.append(reward)
        if render_every and step % render_every == 0:
            frames.append(env.render(size=size))
    return Episode(np.asarray(rewards, dtype=np.float64).reshape(steps, env.n_envs), frames, info)


def mean_actions(policy, backend=None) -> Controller:
    """A `swarmcomm.learn.HistoryPolicy`'s deterministic actions (its Gaussian's means), by
    ``backend`` (an `UpdateBackend`: the one a run trained with; None: autograd's, the
    policy's own forward)."""
    import torch

    from swarmcomm.learn.update.backend import AUTOGRAD

    mean_action = (backend or AUTOGRAD).mean_action

    def act(obs: np.ndarray) -> np.ndarray:
        return mean_action(policy, torch.from_numpy(obs)).numpy()

    return act


def uniform_random(seed: int) -> Controller:
    """Wheel commands drawn uniformly from [-1, 1] at every step: the evaluation's baseline."""
    rng = np.random.default_rng(seed)

    def act(obs: np.ndarray) -> np.ndarray:
        return rng.uniform(-1.0, 1.0, size=(*obs.shape[:2], 2)).astype(np.float32)

    return act


def smooth_random(seed: int, persistence: float = 0.9) -> Controller:
    """Random wheel commands that change smoothly (an AR(1) process clipped to [-1, 1]): robots
    that wander rather than jitter, for a demo."""
    rng = np.random.default_rng(seed)
    previous: np.ndarray | None = None

    def act(obs: np.ndarray) -> np.ndarray:
        nonlocal previous
        if previous is None:
            previous = np.zeros((*obs.shape[:2], 2))
        noise = rng.normal(0.0, 0.5, size=previous.shape)
        previous = np.clip(persistence * previous + (1 - persistence) * 3.0 * noise, -1.0, 1.0)
        return previous

    return act
