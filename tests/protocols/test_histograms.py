import numpy as np
import pytest

from helpers import brute_histogram, random_swarm, rotate_translate
from swarmcomm.protocols import neighbor_histogram_2d


@pytest.mark.parametrize(("n_d", "n_b"), [(4, 8), (3, 5)])
def test_histogram_matches_brute_force(rng, n_d, n_b):
    positions, angles = random_swarm(rng)
    fast = neighbor_histogram_2d(positions, angles, 0.2, n_d, n_b)
    np.testing.assert_array_equal(fast, brute_histogram(positions, angles, 0.2, n_d, n_b))


def test_counts_equal_neighbours_within_radius(rng):
    positions, angles = random_swarm(rng)
    counts = neighbor_histogram_2d(positions, angles, 0.2).sum(axis=(-1, -2))
    d = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    expected = (d <= 0.2).sum(-1) - 1  # minus self
    np.testing.assert_array_equal(counts, expected)


def test_bearing_bins_ahead_and_left():
    positions = np.array([[0.5, 0.5], [0.61, 0.5], [0.5, 0.66]])
    angles = np.zeros(3)
    hist = neighbor_histogram_2d(positions, angles, 0.2)
    assert hist[0, 2, 8 // 2] == 1  # 0.11 m straight ahead: distance bin 2, bearing bin 4
    assert hist[0, 3, 3 * 8 // 4] == 1  # 0.16 m to the left: bearing bin 6
    assert hist[0].sum() == 2


def test_invariant_to_rotation_translation_and_permutation(rng):
    positions, angles = random_swarm(rng)
    hist = neighbor_histogram_2d(positions, angles, 0.2)
    moved_pos, moved_ang = rotate_translate(positions, angles, 1.234, [3.0, -2.0])
    np.testing.assert_array_equal(neighbor_histogram_2d(moved_pos, moved_ang, 0.2), hist)
    perm = rng.permutation(positions.shape[1])
    permuted = neighbor_histogram_2d(positions[:, perm], angles[:, perm], 0.2)
    np.testing.assert_array_equal(permuted, hist[:, perm])


def test_fixed_size_whatever_the_number_of_neighbours(rng):
    for n in (1, 2, 10, 60):
        positions, angles = random_swarm(rng, n_envs=2, n_agents=n)
        assert neighbor_histogram_2d(positions, angles, 0.2).shape == (2, n, 4, 8)
