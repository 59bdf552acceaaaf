"""The neighbour-set protocols: rows against a brute-force reference, and the invariances a
mean embedding relies on (the robots' order does not matter, a robot out of range changes
nothing, a crowd keeps its nearest)."""

import numpy as np
import pytest

from swarmcomm.protocols import HistogramConfig, get_protocol, shortest_path_lengths
from swarmcomm.protocols.neighbour_sets import ROW_DIM
from swarmcomm.sim.scene import Scene

CONFIG = HistogramConfig(radius=0.25, max_neighbours=6)


def features(name: str, positions, angles, points=None, config=CONFIG) -> np.ndarray:
    scene = Scene.from_poses(positions, angles, cutoff=config.radius, points=points)
    return get_protocol(name).features(scene, config)


def split(out: np.ndarray, own: int, row_dim: int, k: int):
    rows = out[:, own : own + k * row_dim].reshape(len(out), k, row_dim)
    return out[:, :own], rows, out[:, own + k * row_dim :]


def brute_rows(positions: np.ndarray, angles: np.ndarray, i: int, config: HistogramConfig):
    """Robot i's rows: every other robot within the radius, nearest first, as the docs say."""
    rows = []
    for j in range(len(positions)):
        offset = positions[j] - positions[i]
        d = np.linalg.norm(offset)
        if j == i or d > config.radius:
            continue
        bearing = np.arctan2(offset[1], offset[0]) - angles[i]
        turn = angles[j] - angles[i]
        rows.append(
            (d, [d / config.radius, np.cos(bearing), np.sin(bearing), np.cos(turn), np.sin(turn)])
        )
    return [row for _, row in sorted(rows, key=lambda r: r[0])][: config.max_neighbours]


def test_rows_are_the_neighbours_in_range_nearest_first(rng):
    positions = rng.uniform(0, 0.3, size=(1, 9, 2))  # crowded: some see more than six
    angles = rng.uniform(-np.pi, np.pi, size=(1, 9))
    _, rows, mask = split(features("set", positions, angles), 0, ROW_DIM, 6)
    for i in range(9):
        expected = brute_rows(positions[0], angles[0], i, CONFIG)
        assert mask[i].sum() == len(expected)
        assert np.allclose(rows[i, : len(expected)], expected)
        assert not rows[i, len(expected) :].any()  # zero padding past the last neighbour
    assert (mask.sum(axis=1) == 6).any()  # some robot had more in range: the nearest six kept


def test_the_order_of_the_robots_does_not_matter(rng):
    positions = rng.uniform(0, 1, size=(2, 12, 2))
    angles = rng.uniform(-np.pi, np.pi, size=(2, 12))
    points = rng.uniform(0, 1, size=(2, 2, 2))
    perm = rng.permutation(12)
    for name, pts in (("set", None), ("set-sp", points), ("set-point", points[:, :1])):
        before = features(name, positions, angles, pts).reshape(2, 12, -1)
        after = features(name, positions[:, perm], angles[:, perm], pts).reshape(2, 12, -1)
        assert np.allclose(after, before[:, perm]), name


def test_a_robot_out_of_range_changes_nothing(rng):
    positions = rng.uniform(0, 0.5, size=(1, 8, 2))
    angles = rng.uniform(-np.pi, np.pi, size=(1, 8))
    points = np.array([[[0.1, 0.1], [0.45, 0.4]]])
    far = np.concatenate([positions, [[[0.95, 0.95]]]], axis=1)  # > radius from everyone
    far_angles = np.concatenate([angles, [[0.3]]], axis=1)
    for name, pts in (("set", None), ("set-sp", points), ("set-point", points[:, :1])):
        before = features(name, positions, angles, pts)
        after = features(name, far, far_angles, pts)
        assert np.array_equal(after[:8], before), name
        assert not after[8][-CONFIG.max_neighbours :].any()  # the far robot sees no one


def test_set_sp_gives_own_views_and_the_neighbours_path_lengths(rng):
    positions = rng.uniform(0, 1, size=(1, 10, 2))
    angles = rng.uniform(-np.pi, np.pi, size=(1, 10))
    points = np.array([[[0.2, 0.2], [0.8, 0.9]]])
    config = HistogramConfig(radius=0.3, max_neighbours=9)
    own, rows, mask = split(features("set-sp", positions, angles, points, config), 10, 7, 9)
    lengths = shortest_path_lengths(positions, points, 0.3)[0]  # [10, 2] metres
    codes = np.where(np.isfinite(lengths), 1 / (1 + lengths / 0.3), 0.0)
    assert np.allclose(own.reshape(10, 2, 5)[:, :, 4], codes)  # the own path lengths
    for i in range(10):
        expected = brute_rows(positions[0], angles[0], i, config)
        assert np.allclose(rows[i, : len(expected), :ROW_DIM], expected)
        others = [
            j for j in np.argsort(np.linalg.norm(positions[0] - positions[0, i], axis=1))
            if j != i and np.linalg.norm(positions[0, j] - positions[0, i]) <= 0.3
        ]  # fmt: skip
        assert np.allclose(rows[i, : len(others), ROW_DIM:], codes[others])
        assert mask[i].sum() == len(others)


def test_the_point_protocols_add_the_own_view_of_the_one_point(rng):
    """set-point and 2d-point: set's rows and 2d's counts after the view of the pursuit task's
    evader, ``[visible, distance / radius, cos, sin of the bearing]``, zeros beyond the radius."""
    positions = rng.uniform(0, 1, size=(2, 10, 2))
    angles = rng.uniform(-np.pi, np.pi, size=(2, 10))
    evader = rng.uniform(0, 1, size=(2, 1, 2))
    with_view = features("set-point", positions, angles, evader)
    counts = features("2d-point", positions, angles, evader)
    np.testing.assert_array_equal(with_view[:, 4:], features("set", positions, angles))
    np.testing.assert_array_equal(counts[:, :-4], features("2d", positions, angles))
    expected = np.zeros((20, 4))
    for e in range(2):
        for i in range(10):
            offset = evader[e, 0] - positions[e, i]
            d = np.linalg.norm(offset)
            if d <= CONFIG.radius:
                bearing = np.arctan2(offset[1], offset[0]) - angles[e, i]
                expected[e * 10 + i] = [1.0, d / CONFIG.radius, np.cos(bearing), np.sin(bearing)]
    assert expected[:, 0].any()  # some robot sees the evader
    np.testing.assert_allclose(with_view[:, :4], expected, atol=1e-12)
    np.testing.assert_allclose(counts[:, -4:], expected, atol=1e-12)


def test_the_cap_is_checked():
    with pytest.raises(ValueError, match="max_neighbours must be >= 1"):
        HistogramConfig(max_neighbours=0)
