"""What every registered task promises (a plugin's tasks included): its declared metrics, reward
shapes, invariance to the robots' order, an environment that runs it, and a frame that draws it."""

import numpy as np
import pytest

from helpers import random_swarm
from swarmcomm import make_env
from swarmcomm.sim.scene import Scene
from swarmcomm.tasks import available_tasks, get_task, metric_names

RADIUS = 0.2
TASK_NAMES = list(available_tasks())


def scene_for(task, positions, angles, points) -> Scene:
    return Scene.from_poses(positions, angles, max(RADIUS, task.min_cutoff), points)


@pytest.mark.parametrize("name", TASK_NAMES)
def test_every_task_scores_every_arena_with_its_declared_metrics(rng, name):
    task = get_task(name)
    positions, angles = random_swarm(rng, n_envs=3, n_agents=8, size=1.0)
    points = task.place_points(rng, 3, 1.0)
    if task.n_points:
        assert points.shape == (3, task.n_points, 2)
        assert ((points >= 0) & (points <= 1.0)).all()
    else:
        assert points is None
    reward, metrics = task.reward(scene_for(task, positions, angles, points), RADIUS)
    assert reward.shape == (3,) and np.isfinite(reward).all()
    assert tuple(metrics) == metric_names(task)  # declared, in the declared order
    assert all(values.shape == (3,) for values in metrics.values())
    assert len(set(metric_names(task))) == len(task.metrics)
    perm = rng.permutation(8)
    permuted, _ = task.reward(scene_for(task, positions[:, perm], angles[:, perm], points), RADIUS)
    np.testing.assert_allclose(permuted, reward, atol=1e-12)


@pytest.mark.parametrize("name", TASK_NAMES)
def test_every_task_runs_with_its_default_protocol_and_draws_a_frame(name):
    task = get_task(name)
    env = make_env(name, task.default_protocol, history=2, n_envs=2, n_agents=6)
    env.reset()
    _, reward, _, info = env.step(np.zeros((2, 6, 2)))
    assert reward.shape == (2,)
    assert tuple(info["metrics"]) == metric_names(task)
    frame = env.render(size=120)
    assert frame.shape == (120, 120, 3) and frame.dtype == np.uint8
