"""A scripted chain builder for the link task: what the arena allows, as an upper bound.

The controller reads what no robot can see: both points and every robot's pose. Per arena it
lays ``k`` slots evenly along the segment between the points, the fewest for which every hop
(point-slot and slot-slot) is at most ``margin * radius``, assigns robots to slots by the least
total travel (Hungarian method, once per episode), and drives each assigned robot to its slot with
a proportional differential-drive law; robots without a slot stand still. When the swarm has
fewer robots than slots, all of them go to slots evenly spread along the segment and no link
can form. A learnt policy should be compared with this, not with 500 (the reward of a link held
from the first step).
"""

import inspect

import numpy as np
from scipy.optimize import linear_sum_assignment

from swarmcomm.env import SwarmEnv
from swarmcomm.plugins import Registry

ARRIVED = 0.005  # m: a robot this close to its slot stops
SLOWDOWN = 0.035  # m: within this distance the robot slows (one control step at top speed)
TURN_GAIN = 0.4  # wheel difference per radian of heading error (top turn rate 20 rad/s)


def chain_slots(
    points: np.ndarray, n_agents: int, reach: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Slots along each arena's segment and how many a link needs.

    Args:
        points: ``[n_envs, 2, 2]`` metres; reach: the longest hop to plan for (m).
    Returns:
        ``(slots [n_envs, n_agents, 2], used [n_envs, n_agents] bool, needed [n_envs] int)``:
        slot ``j < used.sum()`` of an arena lies at fraction ``(j + 1) / (k + 1)`` of the way.
    """
    span = np.linalg.norm(points[:, 1] - points[:, 0], axis=-1)
    needed = np.ceil(span / reach).astype(np.int64) - 1  # hops - 1 relays
    k = np.minimum(needed, n_agents)
    j = np.arange(n_agents)
    fraction = (j[None, :] + 1) / (k[:, None] + 1)  # [n_envs, n_agents]
    slots = points[:, None, 0] + fraction[..., None] * (points[:, None, 1] - points[:, None, 0])
    return slots, j[None, :] < k[:, None], needed


class ChainController:
    """Wheel commands ``[n_envs, n_agents, 2]`` that build a straight chain in every arena.

    Call it with the observations (ignored: it reads ``env`` directly), once per control step.
    """

    task = "link"  # the task it solves (`scripted_controllers`)

    def __init__(self, env: SwarmEnv, margin: float = 0.9) -> None:
        if env.task.n_points != 2:
            raise ValueError(f"the chain controller needs the link task, got {env.task.name!r}")
        self.env = env
        self.reach = margin * env.config.radius
        self._points: np.ndarray | None = None
        self._targets = np.zeros((env.n_envs, env.n_agents, 2))
        self._assigned = np.zeros((env.n_envs, env.n_agents), dtype=bool)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        env = self.env
        if self._points is None or not np.array_equal(self._points, env.points):
            self._plan()
        offset = self._targets - env.positions  # [E, N, 2]
        distance = np.linalg.norm(offset, axis=-1)
        error = np.arctan2(offset[..., 1], offset[..., 0]) - env.angles
        error = (error + np.pi) % (2 * np.pi) - np.pi
        forward = np.clip(distance / SLOWDOWN, 0.0, 1.0) * np.clip(np.cos(error), 0.0, 1.0)
        turn = np.clip(TURN_GAIN * error, -1.0, 1.0)
        wheels = np.stack([forward - turn, forward + turn], axis=-1)
        wheels /= np.maximum(np.abs(wheels).max(axis=-1, keepdims=True), 1.0)
        moving = self._assigned & (distance > ARRIVED)
        return np.where(moving[..., None], wheels, 0.0).astype(np.float32)

    def _plan(self) -> None:
        """Assign robots to slots (least total travel) for the episodes that just started."""
        env = self.env
        self._points = env.points.copy()
        wall = env.spec.radius + 1e-3
        slots, used, _ = chain_slots(env.points, env.n_agents, self.reach)
        slots = np.clip(slots, wall, env.config.arena_size - wall)
        self._assigned[:] = False
        for arena in range(env.n_envs):  # once per episode, not on the stepping path
            arena_slots = slots[arena, used[arena]]
            cost = np.linalg.norm(env.positions[arena, :, None] - arena_slots[None], axis=-1)
            robots, slot_ids = linear_sum_assignment(cost)
            self._targets[arena, robots] = arena_slots[slot_ids]
            self._assigned[arena, robots] = True


# Scripted controllers by name (``platform evaluate --controller NAME``), each solving one task;
# a plugin adds more through the ``swarmcomm.controllers`` entry-point group (a class taking the
# environment, with a ``task`` attribute, registered under the entry point's name).
SCRIPTED_CONTROLLERS: Registry[type] = Registry(
    "controller",
    "swarmcomm.controllers",
    coerce=lambda loaded: loaded if inspect.isclass(loaded) and hasattr(loaded, "task") else None,
)
SCRIPTED_CONTROLLERS.register("chain", ChainController)


def scripted_controllers(task: str) -> dict[str, type]:
    """The scripted controllers that solve ``task``, by name."""
    return {name: c for name, c in SCRIPTED_CONTROLLERS.items() if c.task == task}
