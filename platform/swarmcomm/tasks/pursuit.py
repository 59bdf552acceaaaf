"""The follow-up's pursuit task (Hüttenrauch, Šošić, Neumann, JMLR 2019): catch a fleeing evader.

The evader is a point of interest that moves (no body: robots pass over it). It starts uniform
in the arena's inner 90 % and, every control step, moves ``EVADER_SPEED * dt`` while the robots
move (both decide from the step's start), in the direction the authors' public code gives it: in
the Voronoi diagram of the evader and the robots, inside the arena, take the edge the evader's
cell shares with its nearest robot, of length ``L``, which the line from the evader to that
robot cuts into ``l`` (on the side of ``-eta_v``) and ``L - l``; with ``eta_h`` the unit vector
towards the robot and ``eta_v`` it turned by +90 degrees, the evader heads along

    alpha_h * eta_h - alpha_v * eta_v,   alpha_h = -L / 2,   alpha_v = (l^2 - (L - l)^2) / (2 |x|)

(``|x|`` the distance to that robot): away from it, towards the longer part of the edge, which
grows its cell. The edge is the bisector of the evader and that robot, clipped by the other
robots' bisectors and by the walls, found for every arena at once as an interval along the bisector
(`evader_directions`), where the authors build a Voronoi diagram per step. The nearest robot's
edge always contains the midpoint, so ``0 <= l <= L``.

Reward per step, the authors' formula on our robots: minus the nearest robot's distance to the
evader, capped at the communication radius, over that radius (from -1 to 0). The evader is
caught when a robot's centre comes within ``CAPTURE_DISTANCE`` after a step; the authors end the
episode there, this task keeps the arena's fixed episode length with the evader caught and still
and a reward of 0 from then on: the same return as an episode that ends at the capture, in a
batch of equal-length episodes. Our readings: the evader sees every robot (the authors' sees
those within its observation radius); it runs at twice the robots' top speed, as the authors'
evader runs at twice their pursuers'; capture at 1 cm from a robot's rim.
"""

import numpy as np

from swarmcomm.sim.robot import COLIAS
from swarmcomm.sim.scene import Scene
from swarmcomm.tasks.registry import Canvas, Metric, TaskBase, register_task

EVADER_SPEED = 2.0 * COLIAS.top_speed  # m/s
CAPTURE_DISTANCE = COLIAS.radius + 0.01  # m, robot centre to evader
START_MARGIN = 0.05  # share of the arena's side kept free at each wall when the evader starts
EVADER_COLOR = (220, 20, 60)
CAUGHT_COLOR = (40, 40, 40)
EVADER_RADIUS = 0.012  # m, as drawn


def evader_directions(evader: np.ndarray, robots: np.ndarray, arena_size: float) -> np.ndarray:
    """The unit direction of the evader's next move in every arena (module docstring).

    Args:
        evader: ``[E, 2]`` metres; robots: ``[E, N, 2]`` metres; arena_size: the side (m), walls
            at 0 and at ``arena_size``.
    Returns:
        ``[E, 2]`` unit vectors (straight away from the nearest robot where the edge has no
        length, a corner case).
    """
    arenas = np.arange(len(evader))
    offsets = robots - evader[:, None]  # [E, N, 2] evader to each robot
    distances = np.linalg.norm(offsets, axis=-1)
    nearest = distances.argmin(axis=1)
    towards = offsets[arenas, nearest]  # [E, 2] x, evader to the nearest robot
    gap = np.maximum(distances[arenas, nearest], 1e-12)
    eta_h = towards / gap[:, None]
    eta_v = np.stack([-eta_h[:, 1], eta_h[:, 0]], axis=1)
    low, high = bisector_interval(evader, offsets, nearest, towards, eta_v, arena_size)
    length = high - low
    below = np.clip(-low, 0.0, length)  # l: the edge's part on the -eta_v side
    alpha_h = -length / 2
    alpha_v = (below**2 - (length - below) ** 2) / (2 * gap)
    direction = alpha_h[:, None] * eta_h - alpha_v[:, None] * eta_v
    norm = np.hypot(alpha_h, alpha_v)
    flat = norm <= 1e-12
    norm[flat] = 1.0
    direction[flat] = -eta_h[flat]
    return direction / norm[:, None]


def bisector_interval(
    evader: np.ndarray,
    offsets: np.ndarray,
    nearest: np.ndarray,
    towards: np.ndarray,
    eta_v: np.ndarray,
    arena_size: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The evader's Voronoi edge with its nearest robot as ``midpoint + s * eta_v``, ``s`` in
    ``[low, high]`` ``[E]`` each: the points of the bisector closer to the evader than to every
    other robot (``s * 2 eta_v.o <= |o|^2 - x.o`` for each robot offset ``o``) and inside the
    walls."""
    arenas = np.arange(len(evader))
    slope = 2 * np.einsum("ek,enk->en", eta_v, offsets)  # [E, N]
    room = np.einsum("enk,enk->en", offsets, offsets) - np.einsum("ek,enk->en", towards, offsets)
    slope[arenas, nearest] = 0.0  # the nearest robot's own bisector: no bound along it
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = room / slope
    high = np.where(slope > 0, bound, np.inf).min(axis=1)
    low = np.where(slope < 0, bound, -np.inf).max(axis=1)
    middle = evader + towards / 2
    for axis in range(2):  # the walls at 0 and at arena_size
        step = eta_v[:, axis]
        with np.errstate(divide="ignore", invalid="ignore"):
            to_low, to_high = -middle[:, axis] / step, (arena_size - middle[:, axis]) / step
        high = np.where(step > 0, np.minimum(high, to_high), high)
        high = np.where(step < 0, np.minimum(high, to_low), high)
        low = np.where(step > 0, np.maximum(low, to_low), low)
        low = np.where(step < 0, np.maximum(low, to_high), low)
    return low, high


def nearest_robot_distance(robots: np.ndarray, evader: np.ndarray) -> np.ndarray:
    """``[E]`` metres from the evader ``[E, 2]`` to the nearest robot of ``[E, N, 2]``."""
    return np.linalg.norm(robots - evader[:, None], axis=-1).min(axis=1)


def pursuit_reward(
    robots: np.ndarray, evader: np.ndarray, radius: float, caught: np.ndarray | None = None
) -> np.ndarray:
    """``[E]``: minus the nearest robot's distance capped at ``radius``, over ``radius``; 0 in
    an arena whose evader is caught (``caught`` ``[E]`` bool).

    Args:
        robots: ``[E, N, 2]`` metres; evader: ``[E, 2]`` metres; radius: metres.
    """
    reward = -np.minimum(nearest_robot_distance(robots, evader), radius) / radius
    return reward if caught is None else np.where(caught, 0.0, reward)


@register_task
class PursuitTask(TaskBase):
    """Reward, metrics and the evader's moves of the pursuit task; its one point of interest is
    the evader, its per-arena state whether the evader is caught."""

    name = "pursuit"
    description = "catch an evader twice as fast: reward minus the nearest robot's capped distance"
    n_points = 1
    metrics = (
        Metric("caught", "share of steps with the evader caught", True, "{:.0%}"),
        Metric(
            "evader_distance",
            "distance from the evader to the nearest robot (m)",
            False,
            "{:.3f}",
            "evader distance",
        ),
    )
    default_protocol = "set-point"
    fulfilled_rule = "the evader is caught (a robot's centre within 3 cm of it)"

    def place_points(self, rng: np.random.Generator, n_envs: int, arena_size: float) -> np.ndarray:
        low, high = START_MARGIN * arena_size, (1 - START_MARGIN) * arena_size
        return rng.uniform(low, high, size=(n_envs, 1, 2))

    def episode_state(self, n_envs: int) -> np.ndarray:
        """``[n_envs]`` bool, whether the evader is caught: not at the start."""
        return np.zeros(n_envs, dtype=bool)

    def advance(
        self, scene: Scene, positions: np.ndarray, dt: float, arena_size: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The evader's move, decided from the step's start ``scene`` as the robots move, then
        the capture against the robots' new ``positions`` ``[E, N, 2]``: new points ``[E, 1,
        2]`` and caught ``[E]`` (a caught evader stays where it is)."""
        evader, caught = scene.points[:, 0], self._caught(scene)
        direction = evader_directions(evader, scene.positions, arena_size)
        moved = np.clip(evader + EVADER_SPEED * dt * direction, 0.0, arena_size)
        evader = np.where(caught[:, None], evader, moved)
        caught = caught | (nearest_robot_distance(positions, evader) < CAPTURE_DISTANCE)
        return evader[:, None], caught

    def reward(self, scene: Scene, radius: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reward ``[n_envs]`` and per-step metrics ``{name: [n_envs]}``."""
        caught = self._caught(scene)
        evader = scene.points[:, 0]
        metrics = {
            "caught": caught.astype(np.float64),
            "evader_distance": nearest_robot_distance(scene.positions, evader),
        }
        return pursuit_reward(scene.positions, evader, radius, caught), metrics

    def fulfilled(self, scene: Scene, radius: float) -> np.ndarray:
        """``[n_envs]`` bool: the evader is caught (`fulfilled_rule`)."""
        return self._caught(scene)

    @staticmethod
    def _caught(scene: Scene) -> np.ndarray:
        if scene.task_state is None:  # a scene made outside an episode: judged by its poses
            return nearest_robot_distance(scene.positions, scene.points[:, 0]) < CAPTURE_DISTANCE
        return np.asarray(scene.task_state, dtype=bool)

    def draw(
        self, canvas: Canvas, positions: np.ndarray, points: np.ndarray | None, radius: float
    ) -> None:
        """The evader, a red disc (dark once caught)."""
        evader = points[0]
        caught = nearest_robot_distance(positions[None], points[:, 0])[0] < CAPTURE_DISTANCE
        canvas.disc(evader, EVADER_RADIUS, CAUGHT_COLOR if caught else EVADER_COLOR)
