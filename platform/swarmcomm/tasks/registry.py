"""The task registry: a task places its points of interest and scores a scene."""

from typing import Protocol as Interface

import numpy as np

from swarmcomm.sim.scene import Scene
from swarmcomm.tasks.edge import EdgeTask
from swarmcomm.tasks.link import LinkTask


class Task(Interface):
    """What the environment needs from a task."""

    name: str
    description: str
    n_points: int
    min_cutoff: float  # m, neighbour pairs the reward needs beyond the radius
    metric_names: tuple[str, ...]

    def place_points(
        self, rng: np.random.Generator, n_envs: int, arena_size: float
    ) -> np.ndarray | None:
        """Points of interest ``[n_envs, n_points, 2]`` for new episodes, or None."""
        ...

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Global reward ``[n_envs]`` and per-step metrics ``{name: [n_envs]}``."""
        ...


TASKS: dict[str, Task] = {}


def register_task(task: Task) -> Task:
    if task.name in TASKS:
        raise ValueError(f"task {task.name!r} is already registered")
    TASKS[task.name] = task
    return task


def get_task(name: str) -> Task:
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; allowed: {', '.join(TASKS)}")
    return TASKS[name]


register_task(EdgeTask())
register_task(LinkTask())
