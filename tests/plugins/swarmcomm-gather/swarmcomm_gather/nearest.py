"""``nearest``: distance and bearing of the nearest neighbour within the radius."""

import numpy as np

from swarmcomm.protocols import HistogramConfig, protocol, relative_bearing
from swarmcomm.sim.scene import Scene


@protocol(
    "nearest",
    "distance / radius, cos and sin of the bearing of the nearest neighbour",
    size=lambda config: 3,
)
def nearest_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, 3]``: ``[distance / radius, cos, sin]``; ``[1, 0, 0]`` with no neighbour."""
    pairs = scene.pairs.within(config.radius)
    n_robots = scene.n_envs * scene.n_agents
    nearest = np.full(n_robots, np.inf)
    np.minimum.at(nearest, pairs.first, pairs.distance)
    closest = pairs.distance == nearest[pairs.first]
    out = np.tile([1.0, 0.0, 0.0], (n_robots, 1))
    i = pairs.first[closest]
    bearing = relative_bearing(pairs.offset[closest], scene.angles.reshape(-1)[i])
    out[i] = np.stack(
        [pairs.distance[closest] / config.radius, np.cos(bearing), np.sin(bearing)], 1
    )
    return out
