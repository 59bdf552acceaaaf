"""Shortest paths to points of interest over the communication graph (paper, Section 3.1).

A robot within ``radius`` of a point measures its distance to it. Every robot announces the
shortest path length it knows; a receiver adds its distance to the sender and keeps the minimum.
The fixed point of this exchange is the shortest-path length over the graph whose edges join
robots (and points) at most ``radius`` apart, which we compute directly by vectorized
Bellman-Ford relaxation over all arenas at once.
"""

import numpy as np

from swarmcomm.protocols.histograms import pair_cells
from swarmcomm.sim.neighbors import Pairs, find_pairs, segment_min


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
    links = pairs.within(radius)
    dist = point_distances.reshape(pairs.n_robots, -1)
    lengths = np.where(dist <= radius, dist, np.inf)
    hop = links.distance[:, None]
    for _ in range(pairs.n_agents):
        via = segment_min(lengths[links.second] + hop, links.first, pairs.n_robots, np.inf)
        improved = np.minimum(lengths, via)
        if np.array_equal(improved, lengths):
            break
        lengths = improved
    return lengths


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
    close = pairs.within(radius)
    n_points = lengths.shape[1]
    n_cells = n_distance * n_bearing
    cells = pair_cells(close, angles, radius, n_distance, n_bearing)
    partition = np.full((pairs.n_robots * n_cells, n_points), np.inf)
    np.minimum.at(partition, close.first * n_cells + cells, lengths[close.second])
    partition = partition.reshape(pairs.n_robots, n_distance, n_bearing, n_points)
    return np.moveaxis(partition, -1, 1)
