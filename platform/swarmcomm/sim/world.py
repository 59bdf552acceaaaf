"""Many walled arenas of two-wheeled robots, stepped together in a few pymunk spaces.

Arenas live side by side in shared `pymunk.Space` objects (up to ``arenas_per_space`` each), far
enough apart that they never interact; each space is read and written in bulk with
`pymunk.batch`, so a control step costs a few calls into Chipmunk per space however many robots
there are. (One space for everything is slower beyond ~64 arenas: Chipmunk's broad phase loses
cache locality.) The wheel model (thrust, damping, lateral friction) is evaluated by a compiled
kernel (numba) at every physics sub-step and handed to pymunk as forces, which pymunk integrates
together with the contacts between robots and with the walls.
"""

import numpy as np
import pymunk
import pymunk.batch as pb
from numba import njit

from swarmcomm.sim.robot import COLIAS, RobotSpec

WALL_RADIUS = 0.01  # m; thick walls, the inner face lies exactly on the arena boundary
ARENA_SPACING = 0.5  # m of empty space between neighbouring arenas in the shared space
COLLISION_SLOP = 0.0005  # m; pymunk's default (0.1) is in world units and far too large here
OVERLAP_CORRECTION = 0.5  # fraction of an overlap pymunk removes per sub-step

_READ_STATE = pb.BodyFields.ANGLE | pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY
_WRITE_WRENCH = pb.BodyFields.FORCE | pb.BodyFields.TORQUE
_POSE = pb.BodyFields.POSITION | pb.BodyFields.ANGLE
_FULL = _POSE | pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY


class _Shard:
    """A contiguous block of arenas simulated in one pymunk space."""

    def __init__(
        self,
        n_envs: int,
        n_agents: int,
        arena_size: float,
        spec: RobotSpec,
        sub_dt: float,
        solver_iterations: int,
    ) -> None:
        self.n_robots = n_envs * n_agents
        self.space = _make_space(sub_dt, solver_iterations)
        self.origins = _arena_origins(n_envs, arena_size)
        self.bodies = [
            body
            for origin in self.origins[:, 0]
            for body in _add_arena(self.space, origin, n_agents, arena_size, spec)
        ]
        self.n_rows = self._check_batch_order()
        self._read = pb.Buffer()
        self._wrench = np.zeros((self.n_rows, 3))  # force x, force y, torque
        self._wrench_buffer = pb.Buffer()
        self._wrench_buffer.set_float_buf(self._wrench)

    def _check_batch_order(self) -> int:
        """pymunk.batch visits the robots in insertion order, then the static body."""
        buffer = pb.Buffer()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, buffer)
        ids = np.frombuffer(buffer.int_buf(), dtype=np.uintp)
        expected = np.array([body.id for body in self.bodies], dtype=np.uintp)
        if len(ids) < len(expected) or not np.array_equal(ids[: len(expected)], expected):
            raise RuntimeError("pymunk.batch body order changed; check the pinned pymunk version")
        return len(ids)

    def get(self, fields: pb.BodyFields, width: int) -> np.ndarray:
        """The robots' fields, ``[n_robots, width]`` (a view valid until the next call)."""
        self._read.clear()
        pb.get_space_bodies(self.space, fields, self._read)
        rows = np.frombuffer(self._read.float_buf(), dtype=np.float64)
        return rows.reshape(self.n_rows, width)[: self.n_robots]

    def set_rows(self, fields: pb.BodyFields, robots: np.ndarray) -> None:
        """Write ``robots`` ``[n_robots, width]`` to the fields of every robot."""
        rows = np.zeros((self.n_rows, robots.shape[1]))
        rows[: self.n_robots] = robots
        buffer = pb.Buffer()
        buffer.set_float_buf(rows)
        pb.set_space_bodies(self.space, fields, buffer)

    def apply_wheel_forces(
        self, thrust: np.ndarray, turn: np.ndarray, constants: tuple[float, float, float, float]
    ) -> None:
        """Set every robot's force and torque for the next sub-step from its wheels' thrust
        ``[n_robots]`` (N) and turning torque ``[n_robots]`` (N m) and its current velocity
        (see `SwarmWorld.step`; ``constants`` as `_wheel_constants` gives them)."""
        state = self.get(_READ_STATE, 4)
        _wheel_wrench(state, thrust, turn, *constants, self._wrench)
        pb.set_space_bodies(self.space, _WRITE_WRENCH, self._wrench_buffer)


class SwarmWorld:
    """``n_envs`` independent square arenas, each with ``n_agents`` robots.

    Coordinates are arena-local: each arena is the square ``[0, arena_size]^2`` in metres.

    Args:
        n_envs: number of arenas stepped together.
        n_agents: robots per arena.
        arena_size: side of each square arena in metres.
        spec: robot constants.
        control_dt: seconds per `step` (one policy action).
        substeps: physics sub-steps per control step. With the default 5 (20 ms), a robot at
            top speed moves 7 mm per sub-step, a sixth of its diameter, so robots can never pass
            through each other or the walls, and a head-on impact overlaps by at most 1.4 cm
            for one sub-step before the contact pushes the bodies apart.
        solver_iterations: pymunk contact solver iterations per sub-step.
        arenas_per_space: arenas sharing one pymunk space.
    """

    def __init__(
        self,
        n_envs: int,
        n_agents: int,
        arena_size: float = 1.0,
        spec: RobotSpec = COLIAS,
        control_dt: float = 0.1,
        substeps: int = 5,
        solver_iterations: int = 10,
        arenas_per_space: int = 64,
    ) -> None:
        if n_envs < 1 or n_agents < 1:
            raise ValueError(f"n_envs and n_agents must be >= 1, got {n_envs} and {n_agents}")
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.n_envs, self.n_agents = n_envs, n_agents
        self.arena_size, self.spec = float(arena_size), spec
        self.control_dt, self.substeps = control_dt, substeps
        self.sub_dt = control_dt / substeps
        starts = list(range(0, n_envs, max(1, arenas_per_space)))
        sizes = [min(arenas_per_space, n_envs - start) for start in starts]
        self._shards = [
            _Shard(size, n_agents, self.arena_size, spec, self.sub_dt, solver_iterations)
            for size in sizes
        ]
        self.origins = np.concatenate([shard.origins for shard in self._shards])
        self._robot_slices = [
            slice(start * n_agents, (start + size) * n_agents)
            for start, size in zip(starts, sizes, strict=True)
        ]
        self.positions = np.zeros((n_envs, n_agents, 2))
        self.angles = np.zeros((n_envs, n_agents))
        self._read_pose()

    @property
    def n_robots(self) -> int:
        return self.n_envs * self.n_agents

    @property
    def spaces(self) -> list[pymunk.Space]:
        return [shard.space for shard in self._shards]

    def _get(self, fields: pb.BodyFields, width: int) -> np.ndarray:
        """A field of every robot, ``[n_robots, width]``."""
        return np.concatenate([shard.get(fields, width) for shard in self._shards])

    def _read_pose(self) -> None:
        rows = self._get(_POSE, 3)
        local = rows[:, :2].reshape(self.n_envs, self.n_agents, 2) - self.origins
        self.positions = local
        self.angles = _wrap(rows[:, 2]).reshape(self.n_envs, self.n_agents)

    def set_state(
        self, positions: np.ndarray, angles: np.ndarray, env_ids: np.ndarray | None = None
    ) -> None:
        """Place the robots of some arenas (all when ``env_ids`` is None), at rest.

        Args:
            positions: ``[len(env_ids), n_agents, 2]`` arena-local metres.
            angles: ``[len(env_ids), n_agents]`` radians.
        """
        env_ids = np.arange(self.n_envs) if env_ids is None else np.asarray(env_ids)
        rows = self._get(_FULL, 6)  # x, y, angle, vx, vy, omega
        robots = rows.reshape(self.n_envs, self.n_agents, 6)
        robots[env_ids, :, 0:2] = np.asarray(positions) + self.origins[env_ids]
        robots[env_ids, :, 2] = angles
        robots[env_ids, :, 3:6] = 0.0
        for shard, robot_slice in zip(self._shards, self._robot_slices, strict=True):
            shard.set_rows(_FULL, rows[robot_slice])
        self._read_pose()

    def step(self, wheels: np.ndarray) -> None:
        """Advance one control step with wheel commands held constant.

        At every sub-step the wheel model turns the commands and the current velocities into a
        force and a torque on each body: wheel thrust minus linear and rotational damping, and a
        sideways friction force, capped at ``lateral_friction * m * g``, that cancels sideways
        sliding. pymunk then integrates them together with the contact impulses.

        Args:
            wheels: ``[n_envs, n_agents, 2]`` (left, right) in [-1, 1], the fraction of the
                maximum wheel force; values outside are clipped.
        """
        spec = self.spec
        wheels = np.clip(np.asarray(wheels, dtype=np.float64), -1.0, 1.0).reshape(-1, 2)
        thrust = (wheels[:, 0] + wheels[:, 1]) * spec.max_wheel_force
        turn = (wheels[:, 1] - wheels[:, 0]) * spec.max_wheel_force * 0.5 * spec.wheel_base
        shards = [
            (shard, thrust[robots], turn[robots])
            for shard, robots in zip(self._shards, self._robot_slices, strict=True)
        ]
        constants = _wheel_constants(spec, self.sub_dt)
        for _ in range(self.substeps):
            for shard, shard_thrust, shard_turn in shards:
                shard.apply_wheel_forces(shard_thrust, shard_turn, constants)
                shard.space.step(self.sub_dt)
        self._read_pose()

    def velocities(self) -> np.ndarray:
        """Linear velocities ``[n_envs, n_agents, 2]`` in m/s."""
        return self._get(pb.BodyFields.VELOCITY, 2).reshape(self.n_envs, self.n_agents, 2)


def _make_space(sub_dt: float, solver_iterations: int) -> pymunk.Space:
    space = pymunk.Space()
    space.gravity = (0.0, 0.0)
    space.damping = 1.0  # damping is part of the wheel model
    space.iterations = solver_iterations
    space.collision_slop = COLLISION_SLOP
    # pymunk's collision_bias is the overlap fraction left after one second.
    space.collision_bias = (1.0 - OVERLAP_CORRECTION) ** (1.0 / sub_dt)
    return space


def _arena_origins(n_envs: int, arena_size: float) -> np.ndarray:
    """Lower-left corner of each arena in its space, ``[n_envs, 1, 2]`` metres."""
    side = int(np.ceil(np.sqrt(n_envs)))
    index = np.arange(n_envs)
    pitch = arena_size + ARENA_SPACING
    grid = np.stack([index % side, index // side], axis=-1) * pitch
    return grid[:, None, :].astype(np.float64)


def _add_arena(
    space: pymunk.Space, origin: np.ndarray, n_agents: int, size: float, spec: RobotSpec
) -> list[pymunk.Body]:
    """Four walls (inner faces on the arena boundary) and ``n_agents`` robots at the centre."""
    w = WALL_RADIUS
    ox, oy = origin
    corners = [(-w, -w), (size + w, -w), (size + w, size + w), (-w, size + w)]
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1], strict=True):
        wall = pymunk.Segment(space.static_body, (ox + x0, oy + y0), (ox + x1, oy + y1), w)
        wall.friction = spec.contact_friction
        space.add(wall)
    bodies = []
    for _ in range(n_agents):
        body = pymunk.Body(spec.mass, spec.moment)
        body.position = (ox + size / 2, oy + size / 2)
        shape = pymunk.Circle(body, spec.radius)
        shape.friction = spec.contact_friction
        shape.elasticity = 0.0
        space.add(body, shape)
        bodies.append(body)
    return bodies


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _wheel_constants(spec: RobotSpec, sub_dt: float) -> tuple[float, float, float, float]:
    """The wheel model's linear damping (N s/m), rotational damping (N m s), the gain of the
    force that cancels a sideways velocity in one sub-step (N s/m) and that force's cap (N)."""
    max_side_force = spec.lateral_friction * spec.mass * spec.gravity
    return spec.linear_damping, spec.angular_damping, spec.mass / sub_dt, max_side_force


@njit(cache=True)
def _wheel_wrench(
    state, thrust, turn, linear_damping, angular_damping, side_gain, max_side_force, out
):
    """The wheel model's force and torque of each robot into ``out`` ``[>= R, 3]``, from its
    ``state`` ``[R, 4]`` (angle, vx, vy, omega): wheel thrust minus damping along the heading, a
    capped sideways friction that cancels sliding, wheel torque minus rotational damping."""
    for r in range(len(thrust)):
        cos, sin = np.cos(state[r, 0]), np.sin(state[r, 0])
        vx, vy, omega = state[r, 1], state[r, 2], state[r, 3]
        forward = thrust[r] - linear_damping * (vx * cos + vy * sin)
        side = min(max(-side_gain * (vy * cos - vx * sin), -max_side_force), max_side_force)
        out[r, 0] = forward * cos - side * sin
        out[r, 1] = forward * sin + side * cos
        out[r, 2] = turn[r] - angular_damping * omega
