"""Measures of a swarm's state that no reward uses: how spread out the robots are, and how much
of the line between two points of interest they cover. Evaluation reports them
(`swarmcomm.learn.evaluate`), e.g. to test "the only chance is to spread as wide as possible".
"""

import numpy as np

COVERAGE_SAMPLES = 64  # points along the segment at which coverage is checked


def mean_pairwise_distance(positions: np.ndarray) -> np.ndarray:
    """The mean distance between two different robots of each arena.

    Args:
        positions: ``[n_envs, n_agents, 2]`` metres (at least two robots).
    Returns:
        ``[n_envs]`` metres.
    """
    positions = np.asarray(positions, dtype=np.float64)
    n = positions.shape[1]
    distances = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    return distances.sum(axis=(1, 2)) / (n * (n - 1))


def segment_coverage(
    positions: np.ndarray, points: np.ndarray, radius: float, samples: int = COVERAGE_SAMPLES
) -> np.ndarray:
    """The share of the straight segment between each arena's first two points that lies
    within ``radius`` of some robot (evenly spaced samples along it, ends included).

    Args:
        positions: ``[n_envs, n_agents, 2]``; points: ``[n_envs, n_points >= 2, 2]``; metres.
    Returns:
        ``[n_envs]`` in [0, 1].
    """
    points = np.asarray(points, dtype=np.float64)
    t = np.linspace(0.0, 1.0, samples)[None, :, None]  # [1, S, 1]
    along = points[:, None, 0] + t * (points[:, None, 1] - points[:, None, 0])  # [E, S, 2]
    gaps = np.linalg.norm(along[:, :, None] - np.asarray(positions)[:, None], axis=-1)
    return (gaps.min(axis=2) <= radius).mean(axis=1)
