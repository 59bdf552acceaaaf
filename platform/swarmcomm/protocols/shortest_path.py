"""``2dsp``: per point of interest, the neighbours' shortest paths in distance x bearing cells
(paper, Section 3.1), plus the robot's own view of the point and its own path length.
"""

import numpy as np

from swarmcomm.protocols.path_lengths import shortest_path_partition
from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.scene_features import encode_path_length, own_point_view, shortest_paths
from swarmcomm.sim.scene import Scene

N_POINTS = 2  # the link task's two points; the 2dsp size depends on it


def shortest_path_size(config: HistogramConfig) -> int:
    """Per point: the cells, the own view (4) and the own path length (1)."""
    return N_POINTS * (config.n_cells + 5)


def point_blocks(scene: Scene, config: HistogramConfig) -> tuple[np.ndarray, np.ndarray]:
    """The encoded cells ``[n_robots, n_points, n_cells]`` and the rest of each point's block
    ``[n_robots, n_points, 5]`` (own view, own encoded path length)."""
    lengths = shortest_paths(scene, config.radius)
    partition = shortest_path_partition(
        scene.pairs, scene.angles, lengths, config.radius, config.n_distance, config.n_bearing
    )
    n_robots, n_points = lengths.shape
    cells = encode_path_length(partition, config.radius).reshape(n_robots, n_points, -1)
    own = encode_path_length(lengths, config.radius)[..., None]
    return cells, np.concatenate([own_point_view(scene, config.radius), own], axis=-1)


@protocol(
    "2dsp",
    "per point: distance x bearing cells holding the neighbours' shortest paths, plus own view",
    size=shortest_path_size,
    points=N_POINTS,
)
def shortest_path_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_points * (n_cells + 5)]``, point-major."""
    cells, own = point_blocks(scene, config)
    return np.concatenate([cells, own], axis=-1).reshape(len(cells), -1)
