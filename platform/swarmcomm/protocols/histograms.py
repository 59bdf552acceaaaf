"""Neighbourhood histograms over distance and bearing (paper, Section 3.1).

Bins: ``n_distance`` equal bins over ``[0, radius]`` and ``n_bearing`` equal bins over
``[-pi, pi)``, bearing measured in the observing robot's frame, counter-clockwise positive. So a
neighbour straight ahead falls in bearing bin ``n_bearing // 2`` and one on the robot's left
(+90 degrees) in bin ``3 * n_bearing // 4``.
"""

import numpy as np
from numba import njit

from swarmcomm.sim.neighbors import Pairs, find_pairs


def relative_bearing(offset: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Direction of ``offset`` in a frame rotated by ``heading``, wrapped to [-pi, pi).

    Args:
        offset: ``[..., 2]`` vectors in world coordinates; heading: ``[...]`` radians.
    """
    world = np.arctan2(offset[..., 1], offset[..., 0])
    return (world - heading + np.pi) % (2 * np.pi) - np.pi


def distance_bin(distance: np.ndarray, radius: float, n_distance: int) -> np.ndarray:
    """Index of the distance bin, int64 in ``[0, n_distance)`` (distance == radius -> last)."""
    index = (distance * (n_distance / radius)).astype(np.int64)
    return np.minimum(index, n_distance - 1)


def bearing_bin(bearing: np.ndarray, n_bearing: int) -> np.ndarray:
    """Index of the bearing bin for bearings in [-pi, pi), int64 in ``[0, n_bearing)``."""
    index = np.floor((bearing + np.pi) * (n_bearing / (2 * np.pi))).astype(np.int64)
    return np.clip(index, 0, n_bearing - 1)


def histogram_from_pairs(
    pairs: Pairs, angles: np.ndarray, radius: float, n_distance: int = 4, n_bearing: int = 8
) -> np.ndarray:
    """Counts of neighbours within ``radius`` per distance x bearing cell.

    Args:
        pairs: neighbour pairs with cutoff >= radius.
        angles: headings ``[n_envs, n_agents]``.
    Returns:
        float64 ``[n_envs * n_agents, n_distance, n_bearing]``.
    """
    counts = np.zeros((pairs.n_robots, n_distance, n_bearing))
    headings = np.ascontiguousarray(angles, dtype=np.float64).reshape(-1)
    _count_neighbours(pairs.first, pairs.offset, pairs.distance, headings, radius, counts)
    return counts


@njit(cache=True)
def _count_neighbours(first, offset, distance, headings, radius, counts):
    """`histogram_from_pairs` pair by pair into ``counts`` ``[R, n_distance, n_bearing]``."""
    _, n_distance, n_bearing = counts.shape
    for p in range(len(first)):
        if distance[p] <= radius:
            a = first[p]
            d, b = cell_of(offset[p], distance[p], headings[a], radius, n_distance, n_bearing)
            counts[a, d, b] += 1.0


@njit(cache=True)
def cell_of(offset, distance, heading, radius, n_distance, n_bearing):
    """The (distance, bearing) bin of one neighbour at ``offset`` ``[2]``, as `distance_bin`,
    `bearing_bin` and `relative_bearing` give it, for compiled callers."""
    d = min(int(distance * (n_distance / radius)), n_distance - 1)
    bearing = bearing_of(offset[0], offset[1], heading)
    b = int(np.floor((bearing + np.pi) * (n_bearing / (2 * np.pi))))
    return d, min(max(b, 0), n_bearing - 1)


def neighbor_histogram_2d(
    positions: np.ndarray,
    angles: np.ndarray,
    radius: float,
    n_distance: int = 4,
    n_bearing: int = 8,
) -> np.ndarray:
    """Joint distance x bearing histogram of the *other* robots within ``radius``.

    Args:
        positions: ``[..., N, 2]`` metres; angles: ``[..., N]`` radians.
    Returns:
        counts ``[..., N, n_distance, n_bearing]`` (float64).
    """
    positions = np.asarray(positions, dtype=np.float64)
    batch, n_agents = positions.shape[:-2], positions.shape[-2]
    flat_pos = positions.reshape(-1, n_agents, 2)
    flat_angles = np.asarray(angles, dtype=np.float64).reshape(-1, n_agents)
    pairs = find_pairs(flat_pos, radius)
    counts = histogram_from_pairs(pairs, flat_angles, radius, n_distance, n_bearing)
    return counts.reshape(*batch, n_agents, n_distance, n_bearing)


@njit(cache=True)
def bearing_of(dx, dy, heading):
    """`relative_bearing` of one offset ``(dx, dy)``, for compiled callers."""
    return (np.arctan2(dy, dx) - heading + np.pi) % (2 * np.pi) - np.pi
