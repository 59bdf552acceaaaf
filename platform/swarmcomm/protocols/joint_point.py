"""``2d-point``: the joint distance x bearing histogram of ``2d`` and the robot's own view of the
one point of interest (the pursuit task's evader): ``[visible, distance / radius, cos(bearing),
sin(bearing)]``, zeros when it is farther than the radius, as 2dsp gives the view of each point.
"""

import numpy as np

from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.scene_features import neighbour_histogram, own_point_view
from swarmcomm.sim.scene import Scene

OWN_VIEW = 4


@protocol(
    "2d-point",
    "the 2d histogram and the own view of the one point of interest (pursuit: the evader)",
    size=lambda config: config.n_cells + OWN_VIEW,
    points=1,
)
def joint_point_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_distance * n_bearing + 4]``: the counts, distance-major, then the view."""
    counts = neighbour_histogram(scene, config).reshape(-1, config.n_cells)
    view = own_point_view(scene, config.radius).reshape(len(counts), OWN_VIEW)
    return np.concatenate([counts, view], axis=1)
