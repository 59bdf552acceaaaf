"""``2dsp``: per point of interest, the neighbours' shortest paths in distance x bearing cells
(paper, Section 3.1), plus the robot's own view of the point and its own path length.
"""

import numpy as np
from numba import njit

from swarmcomm.protocols.path_lengths import shortest_path_partition
from swarmcomm.protocols.registry import HistogramConfig, protocol
from swarmcomm.protocols.scene_features import encode_path_length, fill_own_view, shortest_paths
from swarmcomm.sim.scene import Scene

N_POINTS = 2  # the link task's two points; the 2dsp size depends on it


def shortest_path_size(config: HistogramConfig) -> int:
    """Per point: the cells, the own view (4) and the own path length (1)."""
    return N_POINTS * (config.n_cells + 5)


def point_blocks(scene: Scene, config: HistogramConfig) -> tuple[np.ndarray, np.ndarray]:
    """The encoded cells ``[n_robots, n_points, n_cells]`` and the rest of each point's block
    ``[n_robots, n_points, 5]`` (own view, own encoded path length): views into one array
    ``[n_robots, n_points, n_cells + 5]``, the protocol's features point by point."""
    block = point_block(scene, config)
    return block[..., : config.n_cells], block[..., config.n_cells :]


def point_block(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_points, n_cells + 5]``: per point, the encoded cells, the own view and the
    own encoded path length, assembled by one compiled kernel."""
    radius = config.radius
    lengths = shortest_paths(scene, radius)
    n_robots, n_points = lengths.shape
    partition = shortest_path_partition(
        scene.pairs, scene.angles, lengths, radius, config.n_distance, config.n_bearing
    )
    offsets = np.ascontiguousarray(scene.point_offsets().reshape(n_robots, n_points, 2))
    headings = np.ascontiguousarray(scene.angles, dtype=np.float64).reshape(-1)
    block = np.zeros((n_robots, n_points, config.n_cells + 5))
    _assemble(partition.reshape(n_robots, n_points, -1), lengths, offsets, headings, radius, block)
    return block


@njit(cache=True)
def _assemble(partition, lengths, offsets, headings, radius, block):
    """Into ``block`` ``[R, n_points, n_cells + 5]`` (zeros): the encoded partition
    ``[R, n_points, n_cells]``, the own view (`fill_own_view`) and the encoded own length."""
    n_robots, n_points, n_cells = partition.shape
    for r in range(n_robots):
        for k in range(n_points):
            for c in range(n_cells):
                block[r, k, c] = encode_path_length(partition[r, k, c], radius)
            block[r, k, n_cells + 4] = encode_path_length(lengths[r, k], radius)
    fill_own_view(offsets, headings, radius, block[:, :, n_cells : n_cells + 4])


@protocol(
    "2dsp",
    "per point: distance x bearing cells holding the neighbours' shortest paths, plus own view",
    size=shortest_path_size,
    points=N_POINTS,
)
def shortest_path_features(scene: Scene, config: HistogramConfig) -> np.ndarray:
    """``[n_robots, n_points * (n_cells + 5)]``, point-major."""
    block = point_block(scene, config)
    return block.reshape(len(block), -1)
