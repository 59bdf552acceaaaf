"""The observation protocols of the paper (legend of its Figure 3), in a registry.

Every protocol's observation is the robot's IR readings followed by its own features. Feature
encodings (all float, fixed size whatever the number of neighbours):

- histogram counts are raw neighbour counts (0, 1, 2, ...), not normalized, so they mean the same
  thing for any swarm size;
- a shortest-path length ``L`` is encoded as ``1 / (1 + L / radius)``: 1 at the point, falling with
  the path length, and exactly 0 for "no path" (``L = inf``) and for empty cells;
- the robot's own view of a point is ``[visible, distance / radius, cos(bearing), sin(bearing)]``,
  all zero when the point is farther than ``radius``;
- ``2dsp-nopath`` marks a cell whose neighbours have no path with ``NO_PATH_CODE`` (-1), so "a
  neighbour without a path" differs from "no neighbour" (0); ``2dsp-count`` appends the 2d count
  histogram to the 2dsp features. Both are departures from the paper, under names of their own.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swarmcomm.protocols.histograms import histogram_from_pairs, relative_bearing
from swarmcomm.protocols.shortest_paths import shortest_path_partition, shortest_paths_from_pairs
from swarmcomm.sim.scene import Scene


@dataclass(frozen=True)
class HistogramConfig:
    """Communication radius (m) and histogram resolution shared by all protocols."""

    radius: float = 0.2
    n_distance: int = 4
    n_bearing: int = 8

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ValueError(f"radius must be > 0 (metres), got {self.radius}")
        for name in ("n_distance", "n_bearing"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    @property
    def n_cells(self) -> int:
        return self.n_distance * self.n_bearing


FeatureFn = Callable[[Scene, HistogramConfig], np.ndarray]


@dataclass(frozen=True)
class Protocol:
    """An observation protocol.

    Attributes:
        name: registry key, e.g. ``"2d"``.
        description: one line for ``platform list``.
        size: number of features (IR readings excluded) for a histogram config.
        features: ``(scene, config) -> [n_envs * n_agents, size]``.
        needs_points: True when the protocol reads points of interest (only the link task has them).
    """

    name: str
    description: str
    size: Callable[[HistogramConfig], int]
    features: FeatureFn
    needs_points: bool = False


PROTOCOLS: dict[str, Protocol] = {}


def register_protocol(protocol: Protocol) -> Protocol:
    if protocol.name in PROTOCOLS:
        raise ValueError(f"protocol {protocol.name!r} is already registered")
    PROTOCOLS[protocol.name] = protocol
    return protocol


def get_protocol(name: str) -> Protocol:
    if name not in PROTOCOLS:
        raise ValueError(f"unknown protocol {name!r}; allowed: {', '.join(PROTOCOLS)}")
    return PROTOCOLS[name]


def _histogram(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_distance, n_bearing]`` counts, computed once per scene."""
    key = ("histogram", config)
    return scene.cached(
        key,
        lambda: histogram_from_pairs(
            scene.pairs, scene.angles, config.radius, config.n_distance, config.n_bearing
        ),
    )


def shortest_paths(scene: Scene, radius: float) -> np.ndarray:
    """Shortest-path lengths ``[n_robots, n_points]`` for this scene, computed once."""
    return scene.cached(
        ("shortest_paths", radius),
        lambda: shortest_paths_from_pairs(scene.pairs, scene.point_distances(), radius),
    )


def encode_path_length(length: np.ndarray, radius: float) -> np.ndarray:
    """``1 / (1 + length / radius)``; 0 for ``inf``."""
    return 1.0 / (1.0 + length / radius)


def _no_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    return np.zeros((scene.n_envs * scene.n_agents, 0))


def _distance_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    return _histogram(scene, config).sum(axis=2)


def _bearing_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    return _histogram(scene, config).sum(axis=1)


def _independent_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    return np.concatenate(
        [_distance_features(scene, config), _bearing_features(scene, config)], axis=1
    )


def _joint_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    return _histogram(scene, config).reshape(-1, config.n_cells)


def _own_point_view(scene: Scene, radius: float) -> np.ndarray:
    """``[n_robots, n_points, 4]``: visible, distance / radius, cos and sin of the bearing."""
    offsets = scene.point_offsets().reshape(scene.n_envs * scene.n_agents, -1, 2)
    distance = np.linalg.norm(offsets, axis=-1)
    bearing = relative_bearing(offsets, scene.angles.reshape(-1, 1))
    visible = distance <= radius
    view = np.stack(
        [np.ones_like(distance), distance / radius, np.cos(bearing), np.sin(bearing)], axis=-1
    )
    return np.where(visible[..., None], view, 0.0)


def _shortest_path_features(
    scene: Scene, config: HistogramConfig, mark_no_path: bool = False
) -> np.ndarray:
    """Per point: the partition's encoded cells, the own view (4) and the own path length (1).

    With ``mark_no_path``, occupied cells whose neighbours all lack a path hold ``NO_PATH_CODE``.
    """
    lengths = shortest_paths(scene, config.radius)
    partition = shortest_path_partition(
        scene.pairs, scene.angles, lengths, config.radius, config.n_distance, config.n_bearing
    )
    n_robots, n_points = lengths.shape
    cells = encode_path_length(partition, config.radius).reshape(n_robots, n_points, -1)
    if mark_no_path:
        occupied = _joint_features(scene, config)[:, None, :] > 0
        cells = np.where(occupied & (cells == 0), NO_PATH_CODE, cells)
    own = encode_path_length(lengths, config.radius)[..., None]
    per_point = np.concatenate([cells, _own_point_view(scene, config.radius), own], axis=-1)
    return per_point.reshape(n_robots, -1)


def _shortest_path_no_path_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    return _shortest_path_features(scene, config, mark_no_path=True)


def _shortest_path_count_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    return np.concatenate(
        [_shortest_path_features(scene, config), _joint_features(scene, config)], axis=1
    )


N_POINTS = 2  # the link task's two points; the 2dsp size depends on it
NO_PATH_CODE = -1.0  # 2dsp-nopath: a cell with neighbours, none of which has a path

register_protocol(Protocol("sensor", "IR readings only (no histogram)", lambda c: 0, _no_features))
register_protocol(
    Protocol("d", "distance-only histogram", lambda c: c.n_distance, _distance_features)
)
register_protocol(Protocol("b", "bearing-only histogram", lambda c: c.n_bearing, _bearing_features))
register_protocol(
    Protocol(
        "1d",
        "distance and bearing histograms, concatenated",
        lambda c: c.n_distance + c.n_bearing,
        _independent_features,
    )
)
register_protocol(
    Protocol("2d", "joint distance x bearing histogram", lambda c: c.n_cells, _joint_features)
)
register_protocol(
    Protocol(
        "2dsp",
        "per point: distance x bearing cells holding the neighbours' shortest paths, plus own view",
        lambda c: N_POINTS * (c.n_cells + 5),
        _shortest_path_features,
        needs_points=True,
    )
)
register_protocol(
    Protocol(
        "2dsp-count",
        "2dsp plus the 2d count histogram (a departure: the paper's 2dsp drops the counts)",
        lambda c: N_POINTS * (c.n_cells + 5) + c.n_cells,
        _shortest_path_count_features,
        needs_points=True,
    )
)
register_protocol(
    Protocol(
        "2dsp-nopath",
        "2dsp with cells of neighbours without a path marked -1 (a departure: the paper's is 0)",
        lambda c: N_POINTS * (c.n_cells + 5),
        _shortest_path_no_path_features,
        needs_points=True,
    )
)
