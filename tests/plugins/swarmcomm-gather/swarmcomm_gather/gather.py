"""``gather``: the swarm gathers. Reward: minus the mean pairwise distance (metres); a simpler
task than the built-in ``rendezvous`` (no cap at the radius, no action cost)."""

import numpy as np

from swarmcomm.sim.scene import Scene
from swarmcomm.tasks import Metric, TaskBase, register_task

CENTRE = (200, 40, 160)


def mean_pairwise_distance(positions: np.ndarray) -> np.ndarray:
    """``[..., N, 2]`` metres -> ``[...]``: the mean distance over unordered pairs."""
    n = positions.shape[-2]
    distances = np.linalg.norm(positions[..., :, None, :] - positions[..., None, :, :], axis=-1)
    return distances.sum(axis=(-2, -1)) / (n * (n - 1))


@register_task
class Gather(TaskBase):
    name = "gather"
    description = "gather: reward minus the mean pairwise distance (m)"
    metrics = (Metric("mean_distance", "mean distance between robots (m)", higher_is_better=False),)
    default_protocol = "nearest"

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        distance = mean_pairwise_distance(scene.positions)
        return -distance, {"mean_distance": distance}

    def draw(self, canvas, positions: np.ndarray, points, radius: float) -> None:
        """The swarm's centre of mass, as a small magenta disc."""
        canvas.disc(positions.mean(axis=0), 0.01, CENTRE)
