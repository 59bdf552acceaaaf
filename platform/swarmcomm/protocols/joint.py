"""``2d``: the joint distance x bearing histogram (paper, Section 3.1)."""

import numpy as np

from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.scene_features import neighbour_histogram
from swarmcomm.sim.scene import Scene


@protocol("2d", "joint distance x bearing histogram", size=lambda config: config.n_cells)
def joint_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_distance * n_bearing]`` neighbour counts, distance-major."""
    return neighbour_histogram(scene, config).reshape(-1, config.n_cells)
