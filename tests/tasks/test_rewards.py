import numpy as np
import pytest

from helpers import random_swarm, rotate_translate
from swarmcomm.tasks import edge_reward, link_reward, place_link_points


def brute_edge_reward(positions):
    n = len(positions)
    reward = 0.0
    for i in range(n):
        for m in range(i + 1, n):
            d = np.linalg.norm(positions[i] - positions[m])
            reward += 1.0 if 0.10 <= d <= 0.16 else 0.0
            reward -= 5.0 if 0.0 <= d <= 0.07 else 0.0
    return reward


def brute_link_reward(positions, points, radius):
    """Dijkstra by hand over robots + the two points (points connect only via robots)."""
    nodes = [tuple(p) for p in points[:1]] + [tuple(p) for p in positions] + [tuple(points[1])]
    nodes = np.array(nodes)
    n = len(nodes)
    best = [np.inf] * n
    best[0] = 0.0
    done = [False] * n
    for _ in range(n):
        u = min((best[k], k) for k in range(n) if not done[k])[1]
        done[u] = True
        for v in range(n):
            d = np.linalg.norm(nodes[u] - nodes[v])
            if not done[v] and d <= radius and not (u == 0 and v == n - 1):
                best[v] = min(best[v], best[u] + d)
    d_sp = best[-1]
    return 0.0 if np.isinf(d_sp) else np.linalg.norm(points[0] - points[1]) / d_sp


def test_edge_reward_matches_brute_force(rng):
    positions, _ = random_swarm(rng, n_envs=20, n_agents=10, size=0.4)
    fast = edge_reward(positions)
    np.testing.assert_array_equal(fast, [brute_edge_reward(p) for p in positions])
    assert (fast != 0).any()


def test_edge_reward_exact_boundaries():
    positions = np.array([[0.0, 0.0], [0.10, 0.0], [0.10, 0.16], [0.8, 0.8], [0.87, 0.8]])
    # pairs: (0,1)=0.10 edge, (1,2)=0.16 edge, (3,4)=0.07 too close, (0,2)=0.189 none
    assert edge_reward(positions) == 2 - 5


def test_link_reward_matches_brute_force(rng):
    hits = 0
    for _ in range(40):
        positions = rng.uniform(0, 1, size=(10, 2))
        points = place_link_points(rng, 1, 1.0)[0]
        positions[:4] = np.linspace(points[0], points[1], 6)[1:5] + rng.normal(0, 0.02, (4, 2))
        fast = link_reward(positions, points, 0.25)
        expected = brute_link_reward(positions, points, 0.25)
        np.testing.assert_allclose(fast, expected)
        hits += expected > 0
    assert hits > 5


def test_link_reward_is_one_for_a_straight_chain():
    points = np.array([[0.1, 0.5], [0.9, 0.5]])
    positions = np.stack([np.linspace(0.26, 0.74, 4), np.full(4, 0.5)], axis=1)
    np.testing.assert_allclose(link_reward(positions, points, 0.2), 1.0)
    assert link_reward(positions[:3], points, 0.2) == 0.0  # a gap: no link


def test_rewards_invariant_to_rotation_translation_permutation(rng):
    positions, angles = random_swarm(rng, n_envs=10, n_agents=10, size=0.5)
    points = rng.uniform(0, 0.5, size=(10, 2, 2))
    moved, _ = rotate_translate(positions, angles, 2.1, [0.3, 0.1])
    moved_points, _ = rotate_translate(points, np.zeros((10, 2)), 2.1, [0.3, 0.1])
    perm = rng.permutation(10)
    np.testing.assert_array_equal(edge_reward(positions[:, perm]), edge_reward(positions))
    np.testing.assert_allclose(edge_reward(moved), edge_reward(positions))
    base = link_reward(positions, points, 0.2)
    np.testing.assert_allclose(link_reward(moved, moved_points, 0.2), base)
    np.testing.assert_allclose(link_reward(positions[:, perm], points, 0.2), base)


def test_link_points_are_far_apart_and_inside(rng):
    points = place_link_points(rng, 500, 1.0)
    assert (np.linalg.norm(points[:, 0] - points[:, 1], axis=-1) > 0.75).all()
    assert points.min() >= 0 and points.max() <= 1


@pytest.mark.parametrize(
    ("distance", "reward"),
    [
        (0.07, -5.0),  # too close includes 7 cm
        (np.nextafter(0.07, 1.0), 0.0),  # the next float above: neither
        (np.nextafter(0.10, 0.0), 0.0),  # just below 10 cm: not an edge yet
        (0.10, 1.0),  # edges include 10 cm ...
        (0.16, 1.0),  # ... and 16 cm
        (np.nextafter(0.16, 1.0), 0.0),  # just beyond: none
    ],
)
def test_edge_reward_boundaries_exact_in_floating_point(distance, reward):
    # One pair from the origin along x: its computed distance is exactly ``distance``.
    positions = np.array([[0.0, 0.0], [distance, 0.0]])
    assert np.hypot(*(positions[1] - positions[0])) == distance
    assert edge_reward(positions) == reward


def test_the_rendezvous_reward_by_brute_force(rng):
    from swarmcomm.tasks import rendezvous_reward

    positions, radius = rng.uniform(0, 1, size=(4, 6, 2)), 0.3
    expected = [
        -np.mean(
            [
                min(np.linalg.norm(p[i] - p[j]), radius) / radius
                for i in range(6)
                for j in range(i + 1, 6)
            ]
        )
        for p in positions
    ]
    assert np.allclose(rendezvous_reward(positions, radius), expected)


def test_the_environment_charges_a_tasks_action_cost():
    """Rendezvous costs 0.001 per squared wheel command: the same placements with full and
    zero commands differ in reward by exactly that on the first step (the pose still moves,
    so compare the charge against the task's own reward of the step's scene)."""
    from swarmcomm.env import make_env

    env = make_env("rendezvous", "set", history=2, n_envs=2, n_agents=5, episode_steps=10)
    env.reset()
    actions = np.full((2, 5, 2), 0.5, dtype=np.float32)
    _, reward, _, _ = env.step(actions)
    scene_reward, _ = env.task.reward(env.scene, env.config.radius)
    assert np.allclose(reward, scene_reward - 0.001 * 0.25, atol=1e-6)
