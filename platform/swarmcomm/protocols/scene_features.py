"""Building blocks protocols share, each computed once per scene (`Scene.cached`).

Encodings (all float, fixed size whatever the number of neighbours):

- histogram counts are raw neighbour counts (0, 1, 2, ...), not normalized, so they mean the same
  thing for any swarm size;
- a shortest-path length ``L`` is encoded as ``1 / (1 + L / radius)``: 1 at the point, falling with
  the path length, and exactly 0 for "no path" (``L = inf``) and for empty cells;
- the robot's own view of a point is ``[visible, distance / radius, cos(bearing), sin(bearing)]``,
  all zero when the point is farther than ``radius``.
"""

import numpy as np

from swarmcomm.protocols.histograms import histogram_from_pairs, relative_bearing
from swarmcomm.protocols.path_lengths import shortest_paths_from_pairs
from swarmcomm.protocols.registry import HistogramConfig
from swarmcomm.sim.scene import Scene


def neighbour_histogram(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_distance, n_bearing]`` neighbour counts within the radius."""
    return scene.cached(
        ("histogram", config),
        lambda: histogram_from_pairs(
            scene.pairs, scene.angles, config.radius, config.n_distance, config.n_bearing
        ),
    )


def shortest_paths(scene: Scene, radius: float) -> np.ndarray:
    """Shortest-path lengths ``[n_robots, n_points]`` (metres, ``inf``: no chain)."""
    return scene.cached(
        ("shortest_paths", radius),
        lambda: shortest_paths_from_pairs(scene.pairs, scene.point_distances(), radius),
    )


def encode_path_length(length: np.ndarray, radius: float) -> np.ndarray:
    """``1 / (1 + length / radius)``; 0 for ``inf``."""
    return 1.0 / (1.0 + length / radius)


def own_point_view(scene: Scene, radius: float) -> np.ndarray:
    """``[n_robots, n_points, 4]``: visible, distance / radius, cos and sin of the bearing."""
    offsets = scene.point_offsets().reshape(scene.n_envs * scene.n_agents, -1, 2)
    distance = np.linalg.norm(offsets, axis=-1)
    bearing = relative_bearing(offsets, scene.angles.reshape(-1, 1))
    visible = distance <= radius
    view = np.stack(
        [np.ones_like(distance), distance / radius, np.cos(bearing), np.sin(bearing)], axis=-1
    )
    return np.where(visible[..., None], view, 0.0)
