"""Many walled arenas of two-wheeled robots, stepped together in a few pymunk spaces.

Arenas live side by side in shared `pymunk.Space` objects (up to ``arenas_per_space`` each), far
enough apart that they never interact. (One space for everything is slower beyond ~64 arenas:
Chipmunk's broad phase loses cache locality.) A control step is one call into a compiled kernel
(numba) that runs every physics sub-step, space after space, so that a space's bodies stay in the
CPU's caches through its sub-steps (1.5x the throughput at 1,024 arenas): it evaluates the wheel
model (thrust, damping, lateral friction) from each body's velocity, writes it as the body's
force and torque, and steps each space, calling Chipmunk directly (`swarmcomm.sim.chipmunk`);
Chipmunk integrates the forces together with the contacts between robots and with the walls;
poses are read the same way.
Placing robots and reading velocities go through `pymunk.batch`, in bulk.
"""

import numpy as np
import pymunk
import pymunk.batch as pb
from numba import njit

from swarmcomm.sim import chipmunk
from swarmcomm.sim.robot import COLIAS, RobotSpec

WALL_RADIUS = 0.01  # m; thick walls, the inner face lies exactly on the arena boundary
ARENA_SPACING = 0.5  # m of empty space between neighbouring arenas in the shared space
COLLISION_SLOP = 0.0005  # m; pymunk's default (0.1) is in world units and far too large here
OVERLAP_CORRECTION = 0.5  # fraction of an overlap pymunk removes per sub-step

_FULL = (
    pb.BodyFields.POSITION
    | pb.BodyFields.ANGLE
    | pb.BodyFields.VELOCITY
    | pb.BodyFields.ANGULAR_VELOCITY
)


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
        chipmunk.check_space(self.space)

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
        self.solver_iterations, self.arenas_per_space = solver_iterations, arenas_per_space
        chipmunk.check_body_layout()
        self._build_spaces()
        self.positions = np.zeros((n_envs, n_agents, 2))
        self.angles = np.zeros((n_envs, n_agents))
        self._read_pose()

    def _build_spaces(self) -> None:
        """New pymunk spaces with every robot in its arena's corner, at rest."""
        n_envs, n_agents = self.n_envs, self.n_agents
        starts = list(range(0, n_envs, max(1, self.arenas_per_space)))
        sizes = [min(self.arenas_per_space, n_envs - start) for start in starts]
        self._shards = [
            _Shard(size, n_agents, self.arena_size, self.spec, self.sub_dt, self.solver_iterations)
            for size in sizes
        ]
        self.origins = np.concatenate([shard.origins for shard in self._shards])
        self._robot_slices = [
            slice(start * n_agents, (start + size) * n_agents)
            for start, size in zip(starts, sizes, strict=True)
        ]
        self._space_addresses = np.array(
            [chipmunk.address(shard.space._space) for shard in self._shards], dtype=np.uintp
        )
        self._body_addresses = np.array(
            [chipmunk.address(body._body) for shard in self._shards for body in shard.bodies],
            dtype=np.uintp,
        )
        self._shard_starts = np.array([0] + [s.stop for s in self._robot_slices], dtype=np.int64)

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
        rows = np.empty((self.n_robots, 3))
        _read_poses(self._body_addresses, rows)
        local = rows[:, :2].reshape(self.n_envs, self.n_agents, 2) - self.origins
        self.positions = local
        self.angles = _wrap(rows[:, 2]).reshape(self.n_envs, self.n_agents)

    def set_state(
        self, positions: np.ndarray, angles: np.ndarray, env_ids: np.ndarray | None = None
    ) -> None:
        """Place the robots of some arenas (all when ``env_ids`` is None), at rest.

        Placing every arena starts from new pymunk spaces: Chipmunk keeps contacts (and their
        impulses, to warm-start its solver) and a collision tree from step to step, and these
        would carry one episode's physics into the next, so that a run resumed from a
        checkpoint, whose spaces are new, would depart from the run that went on.

        Args:
            positions: ``[len(env_ids), n_agents, 2]`` arena-local metres.
            angles: ``[len(env_ids), n_agents]`` radians.
        """
        env_ids = np.arange(self.n_envs) if env_ids is None else np.asarray(env_ids)
        if len(np.unique(env_ids)) == self.n_envs:
            self._build_spaces()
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
        sliding. Chipmunk then integrates them together with the contact impulses.

        Args:
            wheels: ``[n_envs, n_agents, 2]`` (left, right) in [-1, 1], the fraction of the
                maximum wheel force; values outside are clipped.
        """
        spec = self.spec
        wheels = np.clip(np.asarray(wheels, dtype=np.float64), -1.0, 1.0).reshape(-1, 2)
        thrust = (wheels[:, 0] + wheels[:, 1]) * spec.max_wheel_force
        turn = (wheels[:, 1] - wheels[:, 0]) * spec.max_wheel_force * 0.5 * spec.wheel_base
        _run_substeps(
            chipmunk.SPACE_STEP,
            self._space_addresses,
            self._shard_starts,
            self._body_addresses,
            thrust,
            turn,
            *_wheel_constants(spec, self.sub_dt),
            self.substeps,
            self.sub_dt,
        )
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
def _run_substeps(
    space_step,
    spaces,
    shard_starts,
    bodies,
    thrust,
    turn,
    linear_damping,
    angular_damping,
    side_gain,
    max_side_force,
    substeps,
    sub_dt,
):
    """``substeps`` physics sub-steps of every space (``spaces`` ``[S]``, Chipmunk addresses),
    space after space (arenas in different spaces never interact, so their order changes no
    float), each after setting its robots' (``bodies[shard_starts[s]:shard_starts[s + 1]]``)
    force and torque: wheel thrust ``thrust`` ``[R]`` (N) minus damping along the heading, a capped
    sideways friction that cancels sliding, and the wheels' torque ``turn`` ``[R]`` (N m) minus
    rotational damping, all from the body's current angle and velocities."""
    for s in range(len(spaces)):  # a space's sub-steps in a row: its bodies stay in cache
        for _ in range(substeps):
            for r in range(shard_starts[s], shard_starts[s + 1]):
                body = bodies[r]
                angle = chipmunk.load(body + chipmunk.ANGLE)
                vx = chipmunk.load(body + chipmunk.VELOCITY)
                vy = chipmunk.load(body + chipmunk.VELOCITY + 8)
                omega = chipmunk.load(body + chipmunk.ANGULAR_VELOCITY)
                cos, sin = np.cos(angle), np.sin(angle)
                forward = thrust[r] - linear_damping * (vx * cos + vy * sin)
                side = min(max(-side_gain * (vy * cos - vx * sin), -max_side_force), max_side_force)
                chipmunk.store(body + chipmunk.FORCE, forward * cos - side * sin)
                chipmunk.store(body + chipmunk.FORCE + 8, forward * sin + side * cos)
                chipmunk.store(body + chipmunk.TORQUE, turn[r] - angular_damping * omega)
            chipmunk.space_step(space_step, spaces[s], sub_dt)


@njit(cache=True)
def _read_poses(bodies, out):
    """Each body's position and angle (unwrapped) into ``out`` ``[R, 3]``: x, y, angle."""
    for r in range(len(bodies)):
        out[r, 0] = chipmunk.load(bodies[r] + chipmunk.POSITION)
        out[r, 1] = chipmunk.load(bodies[r] + chipmunk.POSITION + 8)
        out[r, 2] = chipmunk.load(bodies[r] + chipmunk.ANGLE)
