"""Shared test helpers."""

import numpy as np


def random_swarm(rng: np.random.Generator, n_envs: int = 6, n_agents: int = 12, size: float = 0.6):
    """Random (possibly overlapping) positions [E, N, 2] and angles [E, N]."""
    positions = rng.uniform(0.0, size, size=(n_envs, n_agents, 2))
    angles = rng.uniform(-np.pi, np.pi, size=(n_envs, n_agents))
    return positions, angles


def rotate_translate(positions, angles, theta: float, shift):
    """Rotate the whole configuration by theta about the origin, then shift it."""
    c, s = np.cos(theta), np.sin(theta)
    rotation = np.array([[c, -s], [s, c]])
    return positions @ rotation.T + np.asarray(shift), angles + theta
