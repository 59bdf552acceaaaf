"""Every protocol's features against brute-force references, and the invariances they promise."""

import numpy as np
import pytest

from helpers import (
    brute_histogram,
    brute_neighbours,
    floyd_reference,
    random_swarm,
    rotate_translate,
)
from swarmcomm.protocols import HistogramConfig, available_protocols, get_protocol
from swarmcomm.sim.scene import Scene

RADIUS = 0.25
CONFIG = HistogramConfig(RADIUS, 4, 8)


def scene_of(positions, angles, points=None) -> Scene:
    return Scene.from_poses(positions, angles, RADIUS, points)


def features(name, positions, angles, points=None) -> np.ndarray:
    e, n = angles.shape
    return (
        get_protocol(name).features(scene_of(positions, angles, points), CONFIG).reshape(e, n, -1)
    )


def encode(length):
    return np.where(np.isfinite(length), 1.0 / (1.0 + length / RADIUS), 0.0)


def brute_2dsp(positions, angles, points) -> np.ndarray:
    """Per robot and point: 32 cells (best encoded neighbour path), own view (4), own path."""
    n_envs, n_agents, _ = positions.shape
    out = np.zeros((n_envs, n_agents, 2, 37))
    for e in range(n_envs):
        lengths = floyd_reference(positions[e], points[e], RADIUS)  # [N, 2]
        for i in range(n_agents):
            for p in range(2):
                best = np.full(32, np.inf)
                for j, db, bb in brute_neighbours(positions, angles, e, i, RADIUS, 4, 8):
                    best[db * 8 + bb] = min(best[db * 8 + bb], lengths[j, p])
                out[e, i, p, :32] = encode(best)
                to_point = points[e, p] - positions[e, i]
                d = np.hypot(*to_point)
                if d <= RADIUS:
                    bearing = np.arctan2(to_point[1], to_point[0]) - angles[e, i]
                    out[e, i, p, 32:36] = [1.0, d / RADIUS, np.cos(bearing), np.sin(bearing)]
                out[e, i, p, 36] = encode(lengths[i, p])
    return out.reshape(n_envs, n_agents, -1)


def test_count_protocols_match_brute_force(rng):
    positions, angles = random_swarm(rng, n_envs=3, n_agents=12)
    hist = brute_histogram(positions, angles, RADIUS, 4, 8)  # [E, N, 4, 8]
    np.testing.assert_array_equal(features("d", positions, angles), hist.sum(axis=3))
    np.testing.assert_array_equal(features("b", positions, angles), hist.sum(axis=2))
    independent = np.concatenate([hist.sum(axis=3), hist.sum(axis=2)], axis=-1)
    np.testing.assert_array_equal(features("1d", positions, angles), independent)
    np.testing.assert_array_equal(features("2d", positions, angles), hist.reshape(3, 12, 32))
    assert features("sensor", positions, angles).shape == (3, 12, 0)


def test_2dsp_matches_brute_force(rng):
    positions, angles = random_swarm(rng, n_envs=3, n_agents=14, size=0.8)
    points = rng.uniform(0, 0.8, size=(3, 2, 2))
    fast = features("2dsp", positions, angles, points)
    expected = brute_2dsp(positions, angles, points)
    np.testing.assert_allclose(fast, expected, atol=1e-12)
    assert (expected.reshape(3, 14, 2, 37)[..., :32] > 0).any()  # paths seen in cells
    assert (expected.reshape(3, 14, 2, 37)[..., 32] == 1).any()  # a point seen directly


@pytest.mark.parametrize("name", list(available_protocols()))
def test_every_protocol_is_invariant_to_rotation_translation_and_robot_order(rng, name):
    positions, angles = random_swarm(rng, n_envs=2, n_agents=12, size=0.8)
    n_points = get_protocol(name).points
    points = rng.uniform(0, 0.8, size=(2, n_points, 2)) if n_points else None
    base = features(name, positions, angles, points)
    moved, moved_angles = rotate_translate(positions, angles, 0.9, [2.0, -1.0])
    moved_points = None
    if points is not None:
        moved_points, _ = rotate_translate(points, np.zeros((2, n_points)), 0.9, [2.0, -1.0])
    np.testing.assert_allclose(features(name, moved, moved_angles, moved_points), base, atol=1e-9)
    perm = rng.permutation(12)
    permuted = features(name, positions[:, perm], angles[:, perm], points)
    np.testing.assert_allclose(permuted, base[:, perm], atol=1e-12)


@pytest.mark.parametrize("name", list(available_protocols()))
def test_every_protocol_has_one_size_whatever_the_swarm(rng, name):
    sizes = set()
    for n in (1, 5, 30):
        positions, angles = random_swarm(rng, n_envs=2, n_agents=n)
        n_points = get_protocol(name).points
        points = rng.uniform(0, 0.6, size=(2, n_points, 2)) if n_points else None
        out = features(name, positions, angles, points)
        assert out.shape[:2] == (2, n)
        sizes.add(out.shape[2])
    assert sizes == {get_protocol(name).size(CONFIG)}
