"""Random non-overlapping placement of robots in square arenas."""

import numpy as np

MAX_TRIES = 10_000


def random_placement(
    rng: np.random.Generator,
    n_envs: int,
    n_agents: int,
    arena_size: float,
    radius: float,
    gap: float = 0.002,
) -> tuple[np.ndarray, np.ndarray]:
    """Uniform positions without overlap and uniform headings.

    Robots are placed one after another (vectorized over arenas): a candidate is redrawn until
    it keeps ``gap`` metres of free space to the robots already placed and to the walls.

    Returns:
        positions ``[n_envs, n_agents, 2]`` metres and angles ``[n_envs, n_agents]`` radians
        in ``[-pi, pi)``.
    """
    margin = radius + gap
    if arena_size <= 2 * margin:
        raise ValueError(f"arena_size={arena_size} is too small for robots of radius {radius}")
    min_dist2 = (2 * radius + gap) ** 2
    positions = np.zeros((n_envs, n_agents, 2))
    for i in range(n_agents):
        todo = np.arange(n_envs)
        for _ in range(MAX_TRIES):
            candidate = rng.uniform(margin, arena_size - margin, size=(len(todo), 2))
            placed = positions[todo, :i]
            dist2 = ((placed - candidate[:, None, :]) ** 2).sum(-1)
            ok = (dist2 >= min_dist2).all(axis=1)
            positions[todo[ok], i] = candidate[ok]
            todo = todo[~ok]
            if len(todo) == 0:
                break
        else:
            raise ValueError(
                f"could not place {n_agents} robots of radius {radius} m without overlap "
                f"in a {arena_size} m arena"
            )
    angles = rng.uniform(-np.pi, np.pi, size=(n_envs, n_agents))
    return positions, angles
