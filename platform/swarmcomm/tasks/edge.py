"""Task 1, building a graph (paper, Section 4.2): neighbours 10-16 cm apart, none under 7 cm."""

import numpy as np

from swarmcomm.sim.neighbors import Pairs, find_pairs
from swarmcomm.sim.scene import Scene
from swarmcomm.tasks.registry import Canvas, Metric, TaskBase, register_task

EDGE_MIN, EDGE_MAX = 0.10, 0.16  # m, an edge is active in this range (inclusive)
TOO_CLOSE = 0.07  # m, pairs at most this far apart are penalized
PENALTY = 5.0
EDGE_COLOR = (30, 144, 255)
TOO_CLOSE_COLOR = (220, 20, 60)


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


@register_task
class EdgeTask(TaskBase):
    """Reward and metrics of the edge task; no points of interest."""

    name = "edge"
    description = "build a graph: pairs 10-16 cm apart score 1, pairs under 7 cm cost 5"
    min_cutoff = EDGE_MAX  # m, the pairs the reward needs
    metrics = (
        Metric("edges", "pairs 10-16 cm apart, per step", True, "{:.2f}", "edges/step"),
        Metric(
            "too_close", "pairs at most 7 cm apart, per step", False, "{:.2f}", "too close/step"
        ),
    )
    default_protocol = "2d"
    fulfilled_rule = "every robot has a neighbour 10-16 cm away and no two robots are within 7 cm"

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reward ``[n_envs]`` and per-step metrics ``{name: [n_envs]}``."""
        edges, too_close = edge_counts_from_pairs(scene.pairs)
        return edges - PENALTY * too_close, {"edges": edges, "too_close": too_close}

    def fulfilled(self, scene: Scene, radius: float) -> np.ndarray:
        """``[n_envs]`` bool: every robot in an edge, no pair too close (`fulfilled_rule`)."""
        pairs = scene.pairs
        in_range = (pairs.distance >= EDGE_MIN) & (pairs.distance <= EDGE_MAX)
        in_edge = np.bincount(pairs.first[in_range], minlength=scene.n_envs * scene.n_agents)
        everyone = (in_edge.reshape(scene.n_envs, scene.n_agents) > 0).all(axis=1)
        close = np.bincount(pairs.env[pairs.distance <= TOO_CLOSE], minlength=scene.n_envs)
        return everyone & (close == 0)

    def draw(
        self, canvas: Canvas, positions: np.ndarray, points: np.ndarray | None, radius: float
    ) -> None:
        """Pairs in edge range in blue, too-close pairs in red."""
        dist = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
        for a, b in zip(*np.triu_indices(len(positions), k=1), strict=True):
            if EDGE_MIN <= dist[a, b] <= EDGE_MAX:
                canvas.line([positions[a], positions[b]], EDGE_COLOR)
            elif dist[a, b] <= TOO_CLOSE:
                canvas.line([positions[a], positions[b]], TOO_CLOSE_COLOR)
