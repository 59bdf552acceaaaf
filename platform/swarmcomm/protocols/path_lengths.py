"""Shortest paths to points of interest over the communication graph (paper, Section 3.1).

A robot within ``radius`` of a point measures its distance to it. Every robot announces the
shortest path length it knows; a receiver adds its distance to the sender and keeps the minimum.
The fixed point of this exchange is the shortest-path length over the graph whose edges join
robots (and points) at most ``radius`` apart, which we compute directly by Bellman-Ford
relaxation over the pairs of all arenas at once (compiled).
"""

import numpy as np
from numba import njit

from swarmcomm.protocols.histograms import cell_of
from swarmcomm.sim.neighbors import Pairs, find_pairs


def shortest_paths_from_pairs(
    pairs: Pairs, point_distances: np.ndarray, radius: float
) -> np.ndarray:
    """Shortest-path length from every robot to every point.

    Args:
        pairs: neighbour pairs with cutoff >= radius.
        point_distances: ``[n_envs, n_agents, n_points]`` metres.
    Returns:
        ``[n_envs * n_agents, n_points]`` metres, ``inf`` where no chain reaches the point.
    """
    distances = np.ascontiguousarray(point_distances, dtype=np.float64)
    lengths = np.where(distances <= radius, distances, np.inf).reshape(pairs.n_robots, -1)
    _relax(pairs.first, pairs.second, pairs.distance, radius, pairs.n_agents, lengths)
    return lengths


@njit(cache=True)
def _relax(first, second, distance, radius, n_agents, lengths):
    """Shorten ``lengths`` ``[R, n_points]`` in place along the pairs within ``radius`` until
    nothing changes (a chain has fewer than ``n_agents`` hops). Every length is a sum taken from
    the point outwards, hop by hop, so the result does not depend on the order of relaxation."""
    for _ in range(n_agents):
        changed = False
        for p in range(len(first)):
            if distance[p] <= radius:
                a, b = first[p], second[p]
                for k in range(lengths.shape[1]):
                    via = lengths[b, k] + distance[p]
                    if via < lengths[a, k]:
                        lengths[a, k] = via
                        changed = True
        if not changed:
            return


def shortest_path_lengths(positions: np.ndarray, points: np.ndarray, radius: float) -> np.ndarray:
    """Each robot's shortest-path length to each point over the communication graph.

    Args:
        positions: ``[..., N, 2]`` metres; points: ``[..., P, 2]`` metres.
        radius: communication radius in metres (longest hop).
    Returns:
        ``[..., N, P]`` metres, ``inf`` where not connected.
    """
    positions = np.asarray(positions, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    batch, n_agents = positions.shape[:-2], positions.shape[-2]
    flat_pos = positions.reshape(-1, n_agents, 2)
    flat_points = points.reshape(flat_pos.shape[0], -1, 2)
    point_dist = np.linalg.norm(flat_points[:, None, :, :] - flat_pos[:, :, None, :], axis=-1)
    lengths = shortest_paths_from_pairs(find_pairs(flat_pos, radius), point_dist, radius)
    return lengths.reshape(*batch, n_agents, flat_points.shape[1])


def shortest_path_partition(
    pairs: Pairs,
    angles: np.ndarray,
    lengths: np.ndarray,
    radius: float,
    n_distance: int = 4,
    n_bearing: int = 8,
) -> np.ndarray:
    """Per point, the minimum shortest-path length announced by the neighbours in each cell.

    Args:
        pairs: neighbour pairs with cutoff >= radius.
        angles: headings ``[n_envs, n_agents]``.
        lengths: shortest paths ``[n_envs * n_agents, n_points]`` (see above).
    Returns:
        ``[n_envs * n_agents, n_points, n_distance, n_bearing]`` metres, ``inf`` in cells with
        no neighbour or only neighbours without a path.
    """
    partition = np.full((pairs.n_robots, lengths.shape[1], n_distance, n_bearing), np.inf)
    headings = np.ascontiguousarray(angles, dtype=np.float64).reshape(-1)
    _partition(
        pairs.first,
        pairs.second,
        pairs.offset,
        pairs.distance,
        headings,
        lengths,
        radius,
        partition,
    )
    return partition


@njit(cache=True)
def _partition(first, second, offset, distance, headings, lengths, radius, partition):
    """`shortest_path_partition` pair by pair into ``partition`` ``[R, n_points, nd, nb]``."""
    _, n_points, n_distance, n_bearing = partition.shape
    for p in range(len(first)):
        if distance[p] <= radius:
            a = first[p]
            d, b = cell_of(offset[p], distance[p], headings[a], radius, n_distance, n_bearing)
            for k in range(n_points):
                partition[a, k, d, b] = min(partition[a, k, d, b], lengths[second[p], k])
