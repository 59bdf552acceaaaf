"""``2dsp-count``: 2dsp with the 2d count histogram appended (a departure from the paper, whose
2dsp drops the counts: with it, "an empty cell" and "neighbours without a path" look alike)."""

import numpy as np

from swarmcomm.protocols.joint import joint_features
from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.shortest_path import N_POINTS, shortest_path_features, shortest_path_size
from swarmcomm.sim.scene import Scene


@protocol(
    "2dsp-count",
    "2dsp plus the 2d count histogram (a departure: the paper's 2dsp drops the counts)",
    size=lambda config: shortest_path_size(config) + config.n_cells,
    points=N_POINTS,
)
def shortest_path_count_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, 2dsp size + n_cells]``: the 2dsp features, then the 2d counts."""
    return np.concatenate(
        [shortest_path_features(scene, config), joint_features(scene, config)], axis=1
    )
