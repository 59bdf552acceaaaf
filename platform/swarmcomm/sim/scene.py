"""A snapshot of the swarm that protocols and tasks read: poses, neighbour pairs, points."""

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from swarmcomm.sim.neighbors import Pairs, find_pairs


@dataclass
class Scene:
    """Everything local observations and rewards are computed from, for one control step.

    Attributes:
        positions: ``[n_envs, n_agents, 2]`` arena-local metres.
        angles: ``[n_envs, n_agents]`` headings, radians.
        pairs: neighbour pairs within some cutoff (at least every radius used downstream).
        points: ``[n_envs, n_points, 2]`` points of interest in metres, or None.
        task_state: the task's own state per arena (`Task.episode_state`, e.g. whether an
            evader is caught), or None.
    """

    positions: np.ndarray
    angles: np.ndarray
    pairs: Pairs
    points: np.ndarray | None = None
    task_state: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_poses(
        cls,
        positions: np.ndarray,
        angles: np.ndarray,
        cutoff: float,
        points: np.ndarray | None = None,
        task_state: np.ndarray | None = None,
    ) -> "Scene":
        positions = np.asarray(positions, dtype=np.float64)
        angles = np.asarray(angles, dtype=np.float64)
        pairs = find_pairs(positions, cutoff)
        pts = None if points is None else np.asarray(points, dtype=np.float64)
        return cls(positions, angles, pairs, pts, task_state)

    @property
    def n_envs(self) -> int:
        return self.positions.shape[0]

    @property
    def n_agents(self) -> int:
        return self.positions.shape[1]

    def point_offsets(self) -> np.ndarray:
        """Point minus robot position, ``[n_envs, n_agents, n_points, 2]`` metres."""
        return self._point_geometry()[0]

    def point_distances(self) -> np.ndarray:
        """Robot-to-point distances, ``[n_envs, n_agents, n_points]`` metres."""
        return self._point_geometry()[1]

    def _point_geometry(self) -> tuple[np.ndarray, np.ndarray]:
        if self.points is None:
            raise ValueError("this scene has no points of interest")
        if "point_geometry" not in self._cache:
            n_envs, n_agents = self.positions.shape[:2]
            offsets = np.empty((n_envs, n_agents, self.points.shape[1], 2))
            distances = np.empty(offsets.shape[:-1])
            _fill_point_geometry(self.points, self.positions, offsets, distances)
            self._cache["point_geometry"] = offsets, distances
        return self._cache["point_geometry"]

    def cached(self, key: tuple, compute):
        """Memoize a derived quantity (e.g. shortest paths for a radius) for this step."""
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]


@njit(cache=True)
def _fill_point_geometry(points, positions, offsets, distances):
    """Into ``offsets`` ``[E, A, P, 2]`` and ``distances`` ``[E, A, P]``: each point minus each
    robot's position and its length, ``sqrt(dx * dx + dy * dy)`` as ``np.linalg.norm`` takes it."""
    for e in range(positions.shape[0]):
        for a in range(positions.shape[1]):
            for k in range(points.shape[1]):
                dx = points[e, k, 0] - positions[e, a, 0]
                dy = points[e, k, 1] - positions[e, a, 1]
                offsets[e, a, k, 0] = dx
                offsets[e, a, k, 1] = dy
                distances[e, a, k] = np.sqrt(dx * dx + dy * dy)
