"""``spread``: the swarm spreads out. Reward: the mean distance to the swarm's centre (metres).

A task module an experiment file imports (``imports = ["spread_task"]`` in ``spread.toml``,
beside it): no package, no entry point. Every sweep worker imports it too.
"""

import numpy as np

from swarmcomm.sim.scene import Scene
from swarmcomm.tasks import Metric, TaskBase, register_task


@register_task
class Spread(TaskBase):
    name = "spread"
    description = "spread out: reward the mean distance to the swarm's centre (m)"
    metrics = (Metric("spread", "mean distance to the swarm's centre (m)"),)

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        centre = scene.positions.mean(axis=1, keepdims=True)  # [n_envs, 1, 2]
        spread = np.linalg.norm(scene.positions - centre, axis=-1).mean(axis=1)  # [n_envs]
        return spread, {"spread": spread}
