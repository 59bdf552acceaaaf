"""Task 1, building a graph (paper, Section 4.2): neighbours 10-16 cm apart, none under 7 cm."""

import numpy as np

from swarmcomm.sim.neighbors import Pairs, find_pairs
from swarmcomm.sim.scene import Scene

EDGE_MIN, EDGE_MAX = 0.10, 0.16  # m, an edge is active in this range (inclusive)
TOO_CLOSE = 0.07  # m, pairs at most this far apart are penalized
PENALTY = 5.0


def edge_counts_from_pairs(pairs: Pairs) -> tuple[np.ndarray, np.ndarray]:
    """Per arena, the number of unordered pairs in edge range and too close.

    Args:
        pairs: ordered neighbour pairs with cutoff >= ``EDGE_MAX``.
    Returns:
        edges ``[n_envs]`` and too_close ``[n_envs]``, float64.
    """
    d = pairs.distance
    env = pairs.env
    in_range = (d >= EDGE_MIN) & (d <= EDGE_MAX)
    close = d <= TOO_CLOSE
    # Every unordered pair appears twice among the ordered pairs.
    edges = np.bincount(env[in_range], minlength=pairs.n_envs) / 2.0
    too_close = np.bincount(env[close], minlength=pairs.n_envs) / 2.0
    return edges, too_close


def edge_reward(positions: np.ndarray) -> np.ndarray:
    """Edge-task reward: #pairs with 0.10 <= d <= 0.16 minus 5 x #pairs with d <= 0.07.

    Args:
        positions: ``[..., N, 2]`` metres.
    Returns:
        ``[...]`` float64.
    """
    positions = np.asarray(positions, dtype=np.float64)
    batch, n_agents = positions.shape[:-2], positions.shape[-2]
    edges, too_close = edge_counts_from_pairs(
        find_pairs(positions.reshape(-1, n_agents, 2), EDGE_MAX)
    )
    return (edges - PENALTY * too_close).reshape(batch)


class EdgeTask:
    """Reward and metrics of the edge task; no points of interest."""

    name = "edge"
    description = "build a graph: pairs 10-16 cm apart score 1, pairs under 7 cm cost 5"
    n_points = 0
    min_cutoff = EDGE_MAX  # m, the pairs the reward needs
    metric_names = ("edges", "too_close")

    def place_points(self, rng: np.random.Generator, n_envs: int, arena_size: float) -> None:
        return None

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reward ``[n_envs]`` and per-step metrics ``{name: [n_envs]}``."""
        edges, too_close = edge_counts_from_pairs(scene.pairs)
        return edges - PENALTY * too_close, {"edges": edges, "too_close": too_close}
