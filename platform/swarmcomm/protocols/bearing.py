"""``b``: the histogram of the neighbours' bearings (paper, Section 3.1)."""

import numpy as np

from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.scene_features import neighbour_histogram
from swarmcomm.sim.scene import Scene


@protocol("b", "bearing-only histogram", size=lambda config: config.n_bearing)
def bearing_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_bearing]`` neighbour counts per bearing bin."""
    return neighbour_histogram(scene, config).sum(axis=1)
