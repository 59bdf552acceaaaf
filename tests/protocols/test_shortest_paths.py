import numpy as np

from helpers import floyd_reference, random_swarm, rotate_translate
from swarmcomm.protocols import shortest_path_lengths, shortest_path_partition
from swarmcomm.sim import find_pairs


def test_shortest_paths_match_floyd_warshall(rng):
    for _ in range(5):
        positions, _ = random_swarm(rng, n_envs=4, n_agents=12, size=1.0)
        points = rng.uniform(0, 1, size=(4, 2, 2))
        fast = shortest_path_lengths(positions, points, 0.25)
        for e in range(4):
            np.testing.assert_allclose(fast[e], floyd_reference(positions[e], points[e], 0.25))


def test_chain_of_robots():
    positions = np.array([[0.15, 0.5], [0.3, 0.5], [0.45, 0.5], [0.9, 0.9]])
    points = np.array([[0.0, 0.5], [0.6, 0.5]])
    lengths = shortest_path_lengths(positions, points, 0.2)
    np.testing.assert_allclose(lengths[:3, 0], [0.15, 0.3, 0.45])
    np.testing.assert_allclose(lengths[:3, 1], [0.45, 0.3, 0.15])
    assert np.isinf(lengths[3]).all()


def test_shortest_paths_invariant_to_rotation_translation_permutation(rng):
    positions, angles = random_swarm(rng, n_envs=3, n_agents=12, size=1.0)
    points = rng.uniform(0, 1, size=(3, 2, 2))
    lengths = shortest_path_lengths(positions, points, 0.25)
    moved, _ = rotate_translate(positions, angles, 0.7, [1.0, 2.0])
    moved_points, _ = rotate_translate(points, np.zeros((3, 2)), 0.7, [1.0, 2.0])
    np.testing.assert_allclose(shortest_path_lengths(moved, moved_points, 0.25), lengths)
    perm = rng.permutation(12)
    np.testing.assert_allclose(
        shortest_path_lengths(positions[:, perm], points, 0.25), lengths[:, perm]
    )


def test_partition_holds_minimum_announced_path_per_cell(rng):
    positions, angles = random_swarm(rng, n_envs=2, n_agents=15, size=0.8)
    points = rng.uniform(0, 0.8, size=(2, 2, 2))
    radius = 0.25
    lengths = shortest_path_lengths(positions, points, radius).reshape(30, 2)
    pairs = find_pairs(positions, radius)
    partition = shortest_path_partition(pairs, angles, lengths, radius, 4, 8)
    expected = np.full((30, 2, 4, 8), np.inf)
    flat_pos, flat_ang = positions.reshape(-1, 2), angles.reshape(-1)
    for a in range(30):
        for b in range(30):
            if a == b or a // 15 != b // 15:
                continue
            delta = flat_pos[b] - flat_pos[a]
            d = np.hypot(*delta)
            if d > radius:
                continue
            bearing = (np.arctan2(delta[1], delta[0]) - flat_ang[a] + np.pi) % (2 * np.pi) - np.pi
            db, bb = min(int(d / radius * 4), 3), min(int((bearing + np.pi) / (2 * np.pi) * 8), 7)
            expected[a, :, db, bb] = np.minimum(expected[a, :, db, bb], lengths[b])
    np.testing.assert_array_equal(partition, expected)


def test_2dsp_variants_extend_2dsp_without_changing_it(rng):
    from swarmcomm import make_env
    from swarmcomm.protocols.shortest_path_nopath import NO_PATH_CODE

    envs = {
        name: make_env("link", name, history=1, n_envs=4, n_agents=12, seed=7)
        for name in ("2dsp", "2dsp-count", "2dsp-nopath", "2d")
    }
    actions = rng.uniform(-1, 1, (4, 12, 2))
    obs = {}
    for name, env in envs.items():
        env.reset()
        obs[name] = env.step(actions)[0][:, :, -1, 2 + 9 :].reshape(48, -1)
    base, counts = obs["2dsp"], obs["2d"]
    np.testing.assert_array_equal(obs["2dsp-count"], np.concatenate([base, counts], axis=1))
    # nopath: per point, cells that hold a neighbour but no path are -1, the rest as in 2dsp.
    cells = base.reshape(48, 2, 37)[:, :, :32]
    marked = obs["2dsp-nopath"].reshape(48, 2, 37)
    occupied = counts[:, None, :] > 0
    expected = np.where(occupied & (cells == 0), NO_PATH_CODE, cells)
    np.testing.assert_array_equal(marked[:, :, :32], expected)
    np.testing.assert_array_equal(marked[:, :, 32:], base.reshape(48, 2, 37)[:, :, 32:])
    assert (marked == NO_PATH_CODE).any() and (marked[:, :, :32] > 0).any()
