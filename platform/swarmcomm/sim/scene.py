"""A snapshot of the swarm that protocols and tasks read: poses, neighbour pairs, points."""

from dataclasses import dataclass, field

import numpy as np

from swarmcomm.sim.neighbors import Pairs, find_pairs


@dataclass
class Scene:
    """Everything local observations and rewards are computed from, for one control step.

    Attributes:
        positions: ``[n_envs, n_agents, 2]`` arena-local metres.
        angles: ``[n_envs, n_agents]`` headings, radians.
        pairs: neighbour pairs within some cutoff (at least every radius used downstream).
        points: ``[n_envs, n_points, 2]`` points of interest in metres, or None.
    """

    positions: np.ndarray
    angles: np.ndarray
    pairs: Pairs
    points: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_poses(
        cls,
        positions: np.ndarray,
        angles: np.ndarray,
        cutoff: float,
        points: np.ndarray | None = None,
    ) -> "Scene":
        positions = np.asarray(positions, dtype=np.float64)
        angles = np.asarray(angles, dtype=np.float64)
        pairs = find_pairs(positions, cutoff)
        pts = None if points is None else np.asarray(points, dtype=np.float64)
        return cls(positions, angles, pairs, pts)

    @property
    def n_envs(self) -> int:
        return self.positions.shape[0]

    @property
    def n_agents(self) -> int:
        return self.positions.shape[1]

    def point_offsets(self) -> np.ndarray:
        """Point minus robot position, ``[n_envs, n_agents, n_points, 2]`` metres."""
        if self.points is None:
            raise ValueError("this scene has no points of interest")
        if "point_offsets" not in self._cache:
            self._cache["point_offsets"] = self.points[:, None, :, :] - self.positions[:, :, None]
        return self._cache["point_offsets"]

    def point_distances(self) -> np.ndarray:
        """Robot-to-point distances, ``[n_envs, n_agents, n_points]`` metres."""
        return np.linalg.norm(self.point_offsets(), axis=-1)

    def cached(self, key: tuple, compute):
        """Memoize a derived quantity (e.g. shortest paths for a radius) for this step."""
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]
