"""Neighbour pairs within a cutoff distance, over many independent arenas at once.

Every local quantity of the swarm (IR beams, histograms, rewards, shortest paths) only involves
robots closer than some cutoff. `find_pairs` lists those pairs once per step so that everything
downstream works on flat arrays of pairs instead of all-pairs tensors. Small swarms use a dense
all-pairs test per arena (fastest for tens of robots); large swarms use a k-d tree, so the cost
grows with the number of close pairs rather than with the square of the swarm size.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

DENSE_MAX_AGENTS = 48  # above this, the k-d tree beats the dense test


@dataclass(frozen=True)
class Pairs:
    """Ordered pairs (a, b) of distinct robots of the same arena with distance <= cutoff.

    Robots are addressed by flat index ``e * n_agents + i``. Both orders (a, b) and (b, a) are
    present. Pairs are sorted by ``first``, then ``second``, so all pairs of one robot are
    contiguous.

    Attributes:
        first: int64 ``[P]``, the observing robot a.
        second: int64 ``[P]``, the neighbour b.
        offset: float64 ``[P, 2]``, position of b minus position of a, metres.
        distance: float64 ``[P]``, centre distance, metres.
        n_envs, n_agents: the batch shape the indices refer to.
    """

    first: np.ndarray
    second: np.ndarray
    offset: np.ndarray
    distance: np.ndarray
    n_envs: int
    n_agents: int

    @property
    def n_robots(self) -> int:
        return self.n_envs * self.n_agents

    @property
    def env(self) -> np.ndarray:
        """Arena of each pair, int64 ``[P]``."""
        return self.first // self.n_agents

    def within(self, radius: float) -> "Pairs":
        """The subset of pairs with distance <= radius (order kept)."""
        keep = self.distance <= radius
        return Pairs(
            self.first[keep],
            self.second[keep],
            self.offset[keep],
            self.distance[keep],
            self.n_envs,
            self.n_agents,
        )


def find_pairs(positions: np.ndarray, cutoff: float) -> Pairs:
    """All ordered pairs of distinct robots of the same arena within ``cutoff`` metres.

    Args:
        positions: ``[n_envs, n_agents, 2]`` in metres.
        cutoff: largest centre distance in metres (inclusive).
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[-1] != 2:
        raise ValueError(f"positions must have shape [n_envs, n_agents, 2], got {positions.shape}")
    n_envs, n_agents, _ = positions.shape
    if n_agents <= DENSE_MAX_AGENTS:
        return _dense_pairs(positions, cutoff)
    first, second = _tree_pairs(positions, cutoff)
    flat = positions.reshape(-1, 2)
    offset = flat[second] - flat[first]
    distance = np.sqrt(np.einsum("pk,pk->p", offset, offset))
    return Pairs(first, second, offset, distance, n_envs, n_agents)


def _dense_pairs(positions: np.ndarray, cutoff: float) -> Pairs:
    """All-pairs test per arena."""
    n_envs, n_agents, _ = positions.shape
    first, second, offset, distance = _dense_pair_kernel(
        np.ascontiguousarray(positions), cutoff * cutoff
    )
    return Pairs(first, second, offset, distance, n_envs, n_agents)


@njit(cache=True)
def _dense_pair_kernel(positions, cutoff2):
    """Every ordered pair of an arena's robots within ``sqrt(cutoff2)``, in (env, i, j) order:
    flat indices ``a``, ``b``, the offsets ``x_b - x_a`` ``[P, 2]`` and the distances ``[P]``."""
    n_envs, n_agents, _ = positions.shape
    most = n_envs * n_agents * (n_agents - 1)
    first = np.empty(most, np.int64)
    second = np.empty(most, np.int64)
    offset = np.empty((most, 2))
    distance = np.empty(most)
    count = 0
    for e in range(n_envs):
        for i in range(n_agents):
            for j in range(n_agents):
                dx = positions[e, j, 0] - positions[e, i, 0]
                dy = positions[e, j, 1] - positions[e, i, 1]
                dist2 = dx * dx + dy * dy
                if j != i and dist2 <= cutoff2:
                    first[count] = e * n_agents + i
                    second[count] = e * n_agents + j
                    offset[count, 0], offset[count, 1] = dx, dy
                    distance[count] = np.sqrt(dist2)
                    count += 1
    return first[:count], second[:count], offset[:count], distance[:count]


def _tree_pairs(positions: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    n_envs, n_agents, _ = positions.shape
    # Lay the arenas side by side, further apart than the cutoff, so one tree serves all.
    extent = float(np.ptp(positions[..., 0])) + 2.0 * cutoff + 1.0
    shifted = positions.copy()
    shifted[..., 0] += extent * np.arange(n_envs)[:, None]
    tree = cKDTree(shifted.reshape(-1, 2))
    half = tree.query_pairs(cutoff, output_type="ndarray").astype(np.int64)
    first = np.concatenate([half[:, 0], half[:, 1]])
    second = np.concatenate([half[:, 1], half[:, 0]])
    order = np.lexsort((second, first))
    return first[order], second[order]
