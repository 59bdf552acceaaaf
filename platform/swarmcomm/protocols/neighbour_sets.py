"""Neighbour sets (the follow-up's mean-embedding inputs): one row per neighbour within the radius.

``set``: each row is ``[distance / radius, cos(bearing), sin(bearing), cos(heading difference),
sin(heading difference)]`` of a neighbour, the bearing in the observing robot's frame. ``set-sp``
(the link task) adds to each row the neighbour's shortest-path lengths to the two points (coded
``1 / (1 + L / radius)``, 0 for none, as 2dsp codes them) and gives the robot's own view of each
point and its own path lengths first, as 2dsp does. ``set-point`` (the pursuit task) gives the
robot's own view of its one point, the evader (`own_point_view`), before the rows of ``set``.

Rows are ordered nearest first and the order of the robots does not enter them (robots at
exactly equal distances keep their index order, a measure-zero tie). A set holds at most
``max_neighbours`` rows: a robot with more neighbours in range keeps the nearest, and every row
past its last neighbour is zero with mask 0, so the size is fixed whatever the swarm's size and a
set network reads the rows under the mask (`swarmcomm.learn.models`). The layout:
`swarmcomm.protocols.registry.SetLayout`.
"""

import numpy as np

from swarmcomm.protocols.histograms import relative_bearing
from swarmcomm.protocols.registry import HistogramConfig, SetLayout, protocol
from swarmcomm.protocols.scene_features import encode_path_length, own_point_view, shortest_paths
from swarmcomm.sim.scene import Scene

ROW_DIM = 5  # distance / radius, cos and sin of the bearing, cos and sin of the heading difference
N_POINTS = 2  # set-sp: the link task's two points
OWN_SP = N_POINTS * 5  # per point: the own view (4) and the own path length (1)
OWN_VIEW = 4  # set-point: visible, distance / radius, cos and sin of the bearing


def set_layout(config: HistogramConfig) -> SetLayout:
    return SetLayout(own=0, rows=config.max_neighbours, row_dim=ROW_DIM)


def set_sp_layout(config: HistogramConfig) -> SetLayout:
    return SetLayout(own=OWN_SP, rows=config.max_neighbours, row_dim=ROW_DIM + N_POINTS)


def set_point_layout(config: HistogramConfig) -> SetLayout:
    return SetLayout(own=OWN_VIEW, rows=config.max_neighbours, row_dim=ROW_DIM)


def nearest_rows(scene: Scene, config: HistogramConfig) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's neighbours within the radius, nearest first, at most ``max_neighbours``.

    Returns:
        rows ``[n_robots, K, ROW_DIM]`` (zeros past the last neighbour) and the neighbours' flat
        robot indices ``[n_robots, K]`` (-1 past the last).
    """
    k, n_robots = config.max_neighbours, scene.n_envs * scene.n_agents
    pairs = scene.pairs.within(config.radius)
    order = np.lexsort((pairs.second, pairs.distance, pairs.first))  # by robot, then nearest
    first, second = pairs.first[order], pairs.second[order]
    starts = np.searchsorted(first, np.arange(n_robots))
    rank = np.arange(len(first)) - starts[first]
    keep = rank < k
    first, second, rank, order = first[keep], second[keep], rank[keep], order[keep]
    angles = np.asarray(scene.angles, dtype=np.float64).reshape(-1)
    bearing = relative_bearing(pairs.offset[order], angles[first])
    turn = angles[second] - angles[first]
    rows = np.zeros((n_robots, k, ROW_DIM))
    rows[first, rank] = np.stack(
        [
            pairs.distance[order] / config.radius,
            np.cos(bearing),
            np.sin(bearing),
            np.cos(turn),
            np.sin(turn),
        ],
        axis=1,
    )
    neighbours = np.full((n_robots, k), -1, dtype=np.int64)
    neighbours[first, rank] = second
    return rows, neighbours


@protocol(
    "set",
    "the neighbours within the radius, one row each (mean-embedding input)",
    layout=set_layout,
)
def set_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, K * 5 + K]``: the rows, then the mask."""
    rows, neighbours = nearest_rows(scene, config)
    return np.concatenate([rows.reshape(len(rows), -1), neighbours >= 0], axis=1)


@protocol(
    "set-sp",
    "the neighbours' rows with their shortest paths to the two points, and the own view",
    points=N_POINTS,
    layout=set_sp_layout,
)
def set_sp_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, 10 + K * 7 + K]``: per point the own view and own path length, then the rows
    with each neighbour's two coded path lengths, then the mask."""
    rows, neighbours = nearest_rows(scene, config)
    codes = encode_path_length(shortest_paths(scene, config.radius), config.radius)  # [R, 2]
    neighbour_codes = np.where((neighbours >= 0)[..., None], codes[np.maximum(neighbours, 0)], 0.0)
    own = np.concatenate([own_point_view(scene, config.radius), codes[..., None]], axis=2)
    n_robots = len(rows)
    return np.concatenate(
        [
            own.reshape(n_robots, -1),
            np.concatenate([rows, neighbour_codes], axis=2).reshape(n_robots, -1),
            neighbours >= 0,
        ],
        axis=1,
    )


@protocol(
    "set-point",
    "the own view of the one point of interest (pursuit: the evader), then the rows of set",
    points=1,
    layout=set_point_layout,
)
def set_point_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, 4 + K * 5 + K]``: the own view of the point, the rows, the mask."""
    view = own_point_view(scene, config.radius).reshape(scene.n_envs * scene.n_agents, OWN_VIEW)
    return np.concatenate([view, set_features(scene, config)], axis=1)
