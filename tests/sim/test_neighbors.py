import numpy as np

from helpers import random_swarm
from swarmcomm.sim.neighbors import _dense_pairs, _tree_pairs, find_pairs


def brute_pairs(positions, cutoff):
    out = []
    n_envs, n_agents, _ = positions.shape
    for e in range(n_envs):
        for i in range(n_agents):
            for j in range(n_agents):
                if i != j and np.linalg.norm(positions[e, j] - positions[e, i]) <= cutoff:
                    out.append((e * n_agents + i, e * n_agents + j))
    return out


def test_pairs_match_brute_force_and_are_sorted(rng):
    positions, _ = random_swarm(rng)
    pairs = find_pairs(positions, 0.2)
    assert list(zip(pairs.first, pairs.second, strict=True)) == brute_pairs(positions, 0.2)
    flat = positions.reshape(-1, 2)
    np.testing.assert_allclose(pairs.offset, flat[pairs.second] - flat[pairs.first])
    np.testing.assert_allclose(pairs.distance, np.linalg.norm(pairs.offset, axis=1))


def test_tree_and_dense_agree(rng):
    positions, _ = random_swarm(rng, n_envs=3, n_agents=40, size=1.0)
    dense = _dense_pairs(positions, 0.15)
    tree = _tree_pairs(positions, 0.15)
    np.testing.assert_array_equal(dense.first, tree[0])
    np.testing.assert_array_equal(dense.second, tree[1])


def test_large_swarm_uses_tree_and_stays_within_arenas(rng):
    positions = rng.uniform(0, 3.0, size=(2, 200, 2))
    pairs = find_pairs(positions, 0.3)
    assert (pairs.first // 200 == pairs.second // 200).all()
    assert len(pairs.first) == len(brute_pairs(positions, 0.3))
