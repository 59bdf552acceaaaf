"""``1d``: the distance and the bearing histograms, side by side (paper, Section 3.1)."""

import numpy as np

from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.scene_features import neighbour_histogram
from swarmcomm.sim.scene import Scene


@protocol(
    "1d",
    "distance and bearing histograms, concatenated",
    size=lambda config: config.n_distance + config.n_bearing,
)
def independent_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_distance + n_bearing]``: counts per distance bin, then per bearing bin."""
    histogram = neighbour_histogram(scene, config)
    return np.concatenate([histogram.sum(axis=2), histogram.sum(axis=1)], axis=1)
