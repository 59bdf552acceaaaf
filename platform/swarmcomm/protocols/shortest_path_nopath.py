"""``2dsp-nopath``: 2dsp with a cell whose neighbours all lack a path marked ``NO_PATH_CODE``
(a departure from the paper, where "no path" and "no neighbour" both encode to 0)."""

import numpy as np

from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.scene_features import neighbour_histogram
from swarmcomm.protocols.shortest_path import N_POINTS, point_blocks, shortest_path_size
from swarmcomm.sim.scene import Scene

NO_PATH_CODE = -1.0  # a cell with neighbours, none of which has a path


@protocol(
    "2dsp-nopath",
    "2dsp with cells of neighbours without a path marked -1 (a departure: the paper's is 0)",
    size=shortest_path_size,
    points=N_POINTS,
)
def shortest_path_nopath_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_points * (n_cells + 5)]``, laid out as 2dsp."""
    cells, own = point_blocks(scene, config)
    occupied = neighbour_histogram(scene, config).reshape(len(cells), 1, -1) > 0
    cells = np.where(occupied & (cells == 0), NO_PATH_CODE, cells)
    return np.concatenate([cells, own], axis=-1).reshape(len(cells), -1)
