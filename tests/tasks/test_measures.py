"""Evaluation's measures and the tasks' fulfilled rules against brute-force references."""

import itertools

import numpy as np

from swarmcomm.sim.scene import Scene
from swarmcomm.tasks import get_task, link_reward
from swarmcomm.tasks.measures import mean_pairwise_distance, segment_coverage


def test_mean_pairwise_distance_is_the_mean_over_pairs(rng):
    positions = rng.uniform(0, 1, size=(3, 6, 2))
    expected = [
        np.mean([np.linalg.norm(p[a] - p[b]) for a, b in itertools.combinations(range(6), 2)])
        for p in positions
    ]
    assert np.allclose(mean_pairwise_distance(positions), expected)


def test_segment_coverage_by_brute_force(rng):
    positions = rng.uniform(0, 1, size=(4, 5, 2))
    points = rng.uniform(0, 1, size=(4, 2, 2))
    radius = 0.2
    expected = []
    for p, (a, b) in zip(positions, points, strict=True):
        samples = [a + t * (b - a) for t in np.linspace(0, 1, 64)]
        expected.append(np.mean([min(np.linalg.norm(s - q) for q in p) <= radius for s in samples]))
    assert np.allclose(segment_coverage(positions, points, radius), expected)
    # robots on the line every 0.1 m cover all of it; none near it covers none of it
    line = np.array([[[0.1 * k, 0.5] for k in range(11)]])
    across = np.array([[[0.0, 0.5], [1.0, 0.5]]])
    assert segment_coverage(line, across, 0.06)[0] == 1.0
    assert segment_coverage(line + [0, 0.3], across, 0.2)[0] == 0.0


def brute_edge_fulfilled(positions: np.ndarray) -> bool:
    d = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    everyone = all(((row >= 0.10) & (row <= 0.16)).any() for row in d)
    return bool(everyone and (d > 0.07).all())


def test_the_edge_task_is_fulfilled_when_every_robot_has_an_edge_and_none_is_too_close(rng):
    task = get_task("edge")
    square = np.array([[0.3, 0.3], [0.42, 0.3], [0.42, 0.42], [0.3, 0.42]])  # 12 cm sides
    lonely = np.vstack([square, [[0.9, 0.9]]])
    crowded = np.vstack([square, [[0.33, 0.33]]])
    random = rng.uniform(0, 0.5, size=(20, 5, 2))
    scenes = np.concatenate([random, [np.vstack([square, [[0.54, 0.3]]]), lonely, crowded]])
    scene = Scene.from_poses(scenes, np.zeros(scenes.shape[:2]), cutoff=0.2)
    expected = [brute_edge_fulfilled(p) for p in scenes]
    assert list(task.fulfilled(scene, 0.2)) == expected
    assert expected[-3:] == [True, False, False]


def test_the_link_task_is_fulfilled_exactly_when_its_points_are_linked(rng):
    task = get_task("link")
    positions = rng.uniform(0, 1, size=(100, 10, 2))
    points = np.tile([[[0.3, 0.5], [0.7, 0.5]]], (100, 1, 1))
    scene = Scene.from_poses(positions, np.zeros((100, 10)), cutoff=0.24, points=points)
    linked = link_reward(positions, points, 0.24) > 0
    assert 10 < linked.sum() < 90
    assert list(task.fulfilled(scene, 0.24)) == list(linked)


def test_rendezvous_is_fulfilled_when_every_pair_is_in_range():
    task = get_task("rendezvous")
    cluster = np.array([[0.5, 0.5], [0.55, 0.5], [0.5, 0.58], [0.45, 0.45]])
    apart = np.vstack([cluster[:3], [[0.9, 0.1]]])
    scenes = np.stack([cluster, apart])
    scene = Scene.from_poses(scenes, np.zeros((2, 4)), cutoff=0.2)
    assert list(task.fulfilled(scene, 0.2)) == [True, False]
