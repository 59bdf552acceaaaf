"""The pursuit task: the evader's rule against a Voronoi diagram built as the authors build it,
the reward by brute force, a capture that holds for the rest of the episode, an evader that
flees, and training that runs on it."""

import numpy as np
import pytest
from scipy.spatial import Voronoi

from swarmcomm import make_env
from swarmcomm.sim.scene import Scene
from swarmcomm.tasks import evader_directions, get_task, pursuit_reward
from swarmcomm.tasks.pursuit import CAPTURE_DISTANCE, EVADER_SPEED

SIZE = 1.0


def voronoi_direction(evader: np.ndarray, robots: np.ndarray) -> np.ndarray:
    """The authors' construction for one arena: the evader and the robots mirrored across the
    four walls, scipy's Voronoi diagram, the ridge between the evader and its nearest robot,
    its vertices ``a``, ``b`` and the formula on them."""
    nodes = np.vstack([robots, evader])
    mirrored = [nodes]
    for axis, wall in ((0, 0.0), (0, SIZE), (1, 0.0), (1, SIZE)):
        image = nodes.copy()
        image[:, axis] = 2 * wall - image[:, axis]
        mirrored.append(image)
    diagram = Voronoi(np.vstack(mirrored))
    me = len(robots)
    nearest = int(np.linalg.norm(robots - evader, axis=1).argmin())
    ridge = next(
        k for k, pair in enumerate(diagram.ridge_points) if set(pair.tolist()) == {me, nearest}
    )
    a, b = diagram.vertices[diagram.ridge_vertices[ridge]]
    xi = robots[nearest] - evader
    eta_h = xi / np.linalg.norm(xi)
    eta_v = np.array([-eta_h[1], eta_h[0]])
    middle = evader + xi / 2  # where the line evader -> robot crosses the ridge
    on_ridge = np.linalg.norm(a - middle) + np.linalg.norm(b - middle)
    assert np.isclose(on_ridge, np.linalg.norm(b - a))
    length = np.linalg.norm(b - a)
    below = np.linalg.norm(a - middle) if np.dot(b - a, eta_v) > 0 else np.linalg.norm(b - middle)
    alpha_h = -length / 2
    alpha_v = (below**2 - (length - below) ** 2) / (2 * np.linalg.norm(xi))
    return (alpha_h * eta_h - alpha_v * eta_v) / np.hypot(alpha_h, alpha_v)


def test_the_evaders_direction_is_the_voronoi_rule(rng):
    robots = rng.uniform(0.02, 0.98, size=(40, 7, 2))
    evader = rng.uniform(0.05, 0.95, size=(40, 2))
    robots[:5, 0] = evader[:5] + rng.normal(0, 0.02, size=(5, 2))  # a robot close by
    evader[5:10] = rng.uniform(0.0, 0.03, size=(5, 2))  # near a corner
    directions = evader_directions(evader, robots, SIZE)
    expected = np.stack([voronoi_direction(evader[e], robots[e]) for e in range(40)])
    np.testing.assert_allclose(directions, expected, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)


def test_the_evader_runs_from_a_lone_robot(rng):
    robots = np.array([[[0.45, 0.5]]])
    evader = np.array([[0.5, 0.5]])
    direction = evader_directions(evader, robots, SIZE)[0]
    np.testing.assert_allclose(direction, [1.0, 0.0], atol=1e-12)  # away, the edge split evenly


def test_the_reward_by_brute_force(rng):
    robots = rng.uniform(0, 1, size=(6, 5, 2))
    evader = rng.uniform(0, 1, size=(6, 2))
    caught = np.array([False, True, False, False, True, False])
    radius = 0.2
    expected = []
    for e in range(6):
        nearest = min(np.hypot(*(robot - evader[e])) for robot in robots[e])
        expected.append(0.0 if caught[e] else -min(nearest, radius) / radius)
    np.testing.assert_allclose(pursuit_reward(robots, evader, radius, caught), expected)
    assert (pursuit_reward(robots, evader, radius) < 0).all()


def test_a_caught_evader_stays_caught_and_still_for_the_rest_of_the_episode():
    env = make_env("pursuit", "set-point", history=2, n_envs=2, n_agents=3, episode_steps=20)
    positions = np.array([[[0.02, 0.02], [0.6, 0.6], [0.8, 0.2]]] * 2)
    points = np.array([[[0.0, 0.0]], [[0.1, 0.9]]])  # cornered in arena 0: it cannot flee
    env.reset(positions=positions, angles=np.zeros((2, 3)), points=points)
    _, reward, _, info = env.step(np.zeros((2, 3, 2)))
    assert info["metrics"]["caught"].tolist() == [1.0, 0.0]
    assert reward[0] == 0.0 and reward[1] < 0.0
    held = env.points[0].copy()
    for _ in range(18):  # robots drive off; the caught evader stays, its arena scores 0
        _, reward, done, info = env.step(np.ones((2, 3, 2)))
        assert reward[0] == 0.0 and info["metrics"]["caught"][0] == 1.0
    np.testing.assert_array_equal(env.points[0], held)
    assert np.linalg.norm(env.positions[0] - held, axis=1).min() > CAPTURE_DISTANCE
    _, _, done, info = env.step(np.zeros((2, 3, 2)))  # the last step: a new episode starts
    assert done.all() and info["episode"]["caught"][0] == 1.0
    assert not env.task_state.any()


def test_the_evader_moves_at_its_speed_and_keeps_inside_the_walls(rng):
    env = make_env("pursuit", "2d-point", history=1, n_envs=8, n_agents=10, seed=3)
    env.reset()
    before = env.points[:, 0].copy()
    for _ in range(60):
        previous = env.points[:, 0].copy()
        env.step(rng.uniform(-1, 1, size=(8, 10, 2)))
        step = np.linalg.norm(env.points[:, 0] - previous, axis=1)
        assert (step <= EVADER_SPEED * 0.1 + 1e-12).all()
        assert ((env.points >= 0) & (env.points <= 1.0)).all()
    assert not np.allclose(env.points[:, 0], before)


def test_a_scene_without_the_episode_state_is_judged_by_its_poses():
    task = get_task("pursuit")
    positions = np.array([[[0.5, 0.5], [0.1, 0.1]], [[0.5, 0.5], [0.1, 0.1]]])
    points = np.array([[[0.51, 0.5]], [[0.9, 0.9]]])
    scene = Scene.from_poses(positions, np.zeros((2, 2)), 0.2, points)
    assert task.fulfilled(scene, 0.2).tolist() == [True, False]


@pytest.mark.parametrize(("protocol", "network"), [("set-point", "me-nn"), ("2d-point", "history")])
def test_a_policy_trains_on_the_pursuit_task(protocol, network):
    from swarmcomm.learn import TrainConfig, Trainer

    config = TrainConfig(
        task="pursuit",
        protocol=protocol,
        network=network,
        n_agents=4,
        n_envs=2,
        episodes_per_iter=2,
        episode_steps=40,
        iterations=2,
    )
    trainer = Trainer(config)
    rows = [trainer.iterate() for _ in range(2)]
    for row in rows:
        assert -40.0 <= row["return_mean"] <= 0.0  # 40 steps of rewards in [-1, 0]
        assert 0.0 <= row["caught"] <= 1.0 and row["evader_distance"] > 0.0
