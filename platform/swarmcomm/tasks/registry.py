"""The task registry: a task places its points of interest (and moves them, if they move), scores
a scene, declares its metrics and draws its structure. No task code lives here.

A task is a module of its own that registers an instance (or its class) with `register_task`::

    from swarmcomm.tasks import Metric, TaskBase, register_task

    @register_task
    class Rendezvous(TaskBase):
        name = "rendezvous"
        description = "gather: reward minus the mean pairwise distance"
        metrics = (Metric("mean_distance", "mean pairwise distance (m)", higher_is_better=False),)

        def reward(self, scene, radius):
            ...

The built-in tasks are imported by `swarmcomm.tasks`; a user's package adds more through the
``swarmcomm.tasks`` entry-point group (see `swarmcomm.plugins`), loaded before any lookup. The
dashboard, the exports, the report and the renderer read `Task.metrics` and `Task.draw` and never
name a task.
"""

import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol as Interface
from typing import TypeVar

import numpy as np

from swarmcomm.plugins import Registry
from swarmcomm.sim.scene import Scene

Color = tuple[int, int, int]


@dataclass(frozen=True)
class Metric:
    """A per-step task metric: logged as its episode mean, plotted and tabulated by name.

    Attributes:
        name: the MLflow metric key, e.g. ``"linked"``.
        description: one line (units included) for the dashboard and ``platform list``.
        higher_is_better: the direction a comparison reads it in.
        format: how a table prints a mean of it, e.g. ``"{:.0%}"``.
        title: a table's column title (default: the name).
    """

    name: str
    description: str
    higher_is_better: bool = True
    format: str = "{:.2f}"
    title: str = ""

    @property
    def label(self) -> str:
        return self.title or self.name


class Canvas(Interface):
    """What a task draws on (`swarmcomm.render`): world coordinates in metres, RGB colours."""

    def line(self, vertices: Sequence[np.ndarray], color: Color, width: int = 2) -> None: ...

    def disc(self, centre: np.ndarray, radius: float, color: Color) -> None: ...


class Task(Interface):
    """What the environment, the trainer, the analysis and the renderer need from a task."""

    name: str
    description: str
    n_points: int
    min_cutoff: float  # m, neighbour pairs the reward needs beyond the radius
    metrics: tuple[Metric, ...]
    default_protocol: str  # what `platform demo` and `evaluate` use when none is given

    def place_points(
        self, rng: np.random.Generator, n_envs: int, arena_size: float
    ) -> np.ndarray | None:
        """Points of interest ``[n_envs, n_points, 2]`` for new episodes, or None."""
        ...

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Global reward ``[n_envs]`` and per-step metrics ``{metric name: [n_envs]}``."""
        ...

    def draw(
        self, canvas: Canvas, positions: np.ndarray, points: np.ndarray | None, radius: float
    ) -> None:
        """Draw the task's structure for one arena (positions ``[N, 2]``, points ``[P, 2]``)."""
        ...

    def episode_state(self, n_envs: int) -> np.ndarray | None:
        """A task's own state of ``n_envs`` new episodes (one row per arena, e.g. whether an
        evader is caught), or None for a task that has none. The environment keeps it and
        shows it to `reward` as `Scene.task_state`."""
        ...

    def advance(
        self, scene: Scene, positions: np.ndarray, dt: float, arena_size: float
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The points and the task's state after one control step of ``dt`` seconds: points
        that move (an evader) decide from ``scene``, the step's start (its points and
        `Scene.task_state` included), while the robots move to ``positions`` ``[n_envs,
        n_agents, 2]``. Called by the environment after the physics, before it observes."""
        ...

    fulfilled_rule: str  # what `fulfilled` checks, in a line ("" when the task has no rule)
    action_cost: float  # per squared wheel command (mean over robots and wheels), 0 for none

    def fulfilled(self, scene: Scene, radius: float) -> np.ndarray | None:
        """Per arena, is the task fulfilled in this state (``[n_envs]`` bool)? None for a task
        without such a rule. Evaluation counts an episode a success when it is fulfilled in at
        least half of its last 100 steps (`swarmcomm.learn.evaluate`)."""
        ...


class TaskBase:
    """Defaults for a task: no points of interest, no extra neighbour pairs, nothing drawn."""

    name: str = ""
    description: str = ""
    n_points: int = 0
    min_cutoff: float = 0.0
    metrics: tuple[Metric, ...] = ()
    default_protocol: str = "2d"

    def place_points(
        self, rng: np.random.Generator, n_envs: int, arena_size: float
    ) -> np.ndarray | None:
        return None

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        raise NotImplementedError

    def draw(
        self, canvas: Canvas, positions: np.ndarray, points: np.ndarray | None, radius: float
    ) -> None:
        return None

    def episode_state(self, n_envs: int) -> np.ndarray | None:
        return None

    def advance(
        self, scene: Scene, positions: np.ndarray, dt: float, arena_size: float
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        return scene.points, scene.task_state  # points of interest stay put

    fulfilled_rule: str = ""
    action_cost: float = 0.0

    def fulfilled(self, scene: Scene, radius: float) -> np.ndarray | None:
        return None


def metric_names(task: Task) -> tuple[str, ...]:
    return tuple(metric.name for metric in task.metrics)


def _task_from_entry_point(loaded: object) -> "Task | None":
    task = loaded() if inspect.isclass(loaded) else loaded
    return task if hasattr(task, "reward") and hasattr(task, "name") else None


TASKS: Registry[Task] = Registry("task", "swarmcomm.tasks", coerce=_task_from_entry_point)
T = TypeVar("T")


def register_task(task: T) -> T:
    """Add a task instance, or a task class (instantiated with no arguments), under its name.

    Usable as a class decorator; returns its argument.
    """
    instance = task() if isinstance(task, type) else task
    if not instance.name:
        raise ValueError(f"task {task!r} has no name")
    TASKS.register(instance.name, instance)
    return task


def get_task(name: str) -> Task:
    """The task ``name``, built-in or from an installed plugin."""
    return TASKS.lookup(name)


def available_tasks() -> Registry[Task]:
    """Every registered task by name, the plugins' included."""
    return TASKS


def all_metrics() -> dict[str, Metric]:
    """Every registered task's metrics by name (the first declaration of a shared name)."""
    found: dict[str, Metric] = {}
    for task in available_tasks().values():
        for metric in task.metrics:
            found.setdefault(metric.name, metric)
    return found
