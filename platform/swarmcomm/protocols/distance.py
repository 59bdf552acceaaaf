"""``d``: the histogram of the neighbours' distances (paper, Section 3.1)."""

import numpy as np

from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.scene_features import neighbour_histogram
from swarmcomm.sim.scene import Scene


@protocol("d", "distance-only histogram", size=lambda config: config.n_distance)
def distance_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_distance]`` neighbour counts per distance bin."""
    return neighbour_histogram(scene, config).sum(axis=2)
