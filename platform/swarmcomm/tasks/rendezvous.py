"""The follow-up's rendezvous task (Hüttenrauch, Šošić, Neumann, JMLR 2019): the swarm gathers.

Reward per step, our reading of the authors' public code on our robots:

    - mean over pairs i < j of min(d_ij, r) / r   -   0.001 * mean over robots and wheels of a^2

with ``d_ij`` the distance between robot centres, ``r`` the communication radius (a pair out of
range counts as 1, the most) and ``a`` the wheel commands in [-1, 1]. The first term is this
module's; the action cost is the task's declared ``action_cost``, which the environment charges
on the commands it applies. The task is fulfilled when every pair is within the radius.
"""

import numpy as np

from swarmcomm.sim.scene import Scene
from swarmcomm.tasks.measures import mean_pairwise_distance
from swarmcomm.tasks.registry import Canvas, Metric, TaskBase, register_task

ACTION_COST = 0.001  # per squared wheel command, averaged over robots and wheels
CENTRE_COLOR = (200, 40, 160)


def capped_distances(positions: np.ndarray, radius: float) -> np.ndarray:
    """``[n_envs, n_agents, n_agents]`` pairwise distances over the radius, capped at 1."""
    distances = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    return np.minimum(distances / radius, 1.0)


def rendezvous_reward(positions: np.ndarray, radius: float) -> np.ndarray:
    """``[n_envs]``: minus the mean over pairs of min(d, r) / r (the action cost aside).

    Args:
        positions: ``[n_envs, n_agents, 2]`` metres; radius: metres.
    """
    positions = np.asarray(positions, dtype=np.float64)
    n = positions.shape[1]
    upper = np.triu_indices(n, k=1)
    return -capped_distances(positions, radius)[:, upper[0], upper[1]].mean(axis=1)


@register_task
class RendezvousTask(TaskBase):
    """Reward and metrics of the rendezvous task; no points of interest."""

    name = "rendezvous"
    description = "gather: reward minus the mean capped pair distance over r, minus an action cost"
    metrics = (
        Metric("mean_distance", "mean distance between two robots (m)", False, "{:.3f}"),
        Metric("in_range", "share of pairs within the radius", True, "{:.0%}", "pairs in range"),
    )
    default_protocol = "set"
    action_cost = ACTION_COST
    fulfilled_rule = "every pair of robots is within the communication radius"

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reward ``[n_envs]`` (without the action cost) and per-step metrics."""
        capped = capped_distances(scene.positions, radius)
        n = scene.n_agents
        upper = np.triu_indices(n, k=1)
        pairs = capped[:, upper[0], upper[1]]
        metrics = {
            "mean_distance": mean_pairwise_distance(scene.positions),
            "in_range": (pairs < 1.0).mean(axis=1),
        }
        return -pairs.mean(axis=1), metrics

    def fulfilled(self, scene: Scene, radius: float) -> np.ndarray:
        n = scene.n_agents
        upper = np.triu_indices(n, k=1)
        return (capped_distances(scene.positions, radius)[:, upper[0], upper[1]] < 1.0).all(axis=1)

    def draw(
        self, canvas: Canvas, positions: np.ndarray, points: np.ndarray | None, radius: float
    ) -> None:
        """The swarm's centre of mass, a small magenta disc."""
        canvas.disc(positions.mean(axis=0), 0.01, CENTRE_COLOR)
