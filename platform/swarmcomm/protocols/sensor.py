"""``sensor``: the IR readings alone, no communication (paper, Figure 3)."""

import numpy as np

from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.sim.scene import Scene


@protocol("sensor", "IR readings only (no histogram)", size=lambda config: 0)
def sensor_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, 0]``: nothing beyond the IR readings every observation starts with."""
    return np.zeros((scene.n_envs * scene.n_agents, 0))
