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
from numba import njit, vectorize

from swarmcomm.protocols.histograms import bearing_of, histogram_from_pairs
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


@vectorize(["float64(float64, float64)"], cache=True)
def encode_path_length(length: float, radius: float) -> float:
    """``1 / (1 + length / radius)``; 0 for ``inf`` (a ufunc: any shapes that broadcast)."""
    if length == np.inf:
        return 0.0
    return 1.0 / (1.0 + length / radius)


def own_point_view(scene: Scene, radius: float) -> np.ndarray:
    """``[n_robots, n_points, 4]``: visible, distance / radius, cos and sin of the bearing."""
    offsets = scene.point_offsets().reshape(scene.n_envs * scene.n_agents, -1, 2)
    view = np.zeros((*offsets.shape[:2], 4))
    headings = np.ascontiguousarray(scene.angles).reshape(-1)
    fill_own_view(np.ascontiguousarray(offsets), headings, radius, view)
    return view


@njit(cache=True)
def fill_own_view(offsets, headings, radius, view):
    """`own_point_view` into ``view`` ``[R, n_points, 4]`` (zeros beyond ``radius``), the bearing
    as `relative_bearing` gives it."""
    for r in range(offsets.shape[0]):
        for k in range(offsets.shape[1]):
            dx, dy = offsets[r, k, 0], offsets[r, k, 1]
            distance = np.sqrt(dx * dx + dy * dy)
            if distance <= radius:
                bearing = bearing_of(dx, dy, headings[r])
                view[r, k, 0] = 1.0
                view[r, k, 1] = distance / radius
                view[r, k, 2] = np.cos(bearing)
                view[r, k, 3] = np.sin(bearing)
