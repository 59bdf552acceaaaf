"""The compiled sub-step loop (`swarmcomm.sim.chipmunk`) against the wheel model stepped
through pymunk's own API, and the guard on Chipmunk's struct layout."""

import math

import numpy as np
import pytest

from swarmcomm.sim import SwarmWorld, chipmunk, random_placement


def step_through_pymunk(world: SwarmWorld, wheels: np.ndarray) -> None:
    """One control step as pymunk's API does it: each body's force and torque from its own
    getters, then ``Space.step``, sub-step by sub-step."""
    spec = world.spec
    wheels = np.clip(wheels, -1.0, 1.0).reshape(-1, 2)
    thrust = (wheels[:, 0] + wheels[:, 1]) * spec.max_wheel_force
    turn = (wheels[:, 1] - wheels[:, 0]) * spec.max_wheel_force * 0.5 * spec.wheel_base
    side_gain = spec.mass / world.sub_dt
    max_side = spec.lateral_friction * spec.mass * spec.gravity
    bodies = [body for shard in world._shards for body in shard.bodies]
    for _ in range(world.substeps):
        for shard in world._shards:
            for body in shard.bodies:
                r = bodies.index(body)
                cos, sin = math.cos(body.angle), math.sin(body.angle)
                vx, vy = body.velocity
                forward = thrust[r] - spec.linear_damping * (vx * cos + vy * sin)
                side = min(max(-side_gain * (vy * cos - vx * sin), -max_side), max_side)
                body.force = (forward * cos - side * sin, forward * sin + side * cos)
                body.torque = turn[r] - spec.angular_damping * body.angular_velocity
            shard.space.step(world.sub_dt)
    world._read_pose()


@pytest.mark.parametrize("arenas_per_space", [3, 2], ids=["one space", "two spaces"])
def test_compiled_substeps_equal_pymunk_api_steps_exactly(arenas_per_space):
    """Bit for bit, over 40 control steps of random (partly clipped) wheel commands, with
    robots meeting each other and the walls."""
    rng = np.random.default_rng(3)
    positions, angles = random_placement(rng, 3, 8, 0.5, 0.02)
    worlds = [SwarmWorld(3, 8, arena_size=0.5, arenas_per_space=arenas_per_space) for _ in "ab"]
    for world in worlds:
        world.set_state(positions, angles)
    compiled, reference = worlds
    for _ in range(40):
        wheels = rng.uniform(-1.3, 1.3, (3, 8, 2))
        compiled.step(wheels)
        step_through_pymunk(reference, wheels)
        np.testing.assert_array_equal(compiled.positions, reference.positions)
        np.testing.assert_array_equal(compiled.angles, reference.angles)
    np.testing.assert_array_equal(compiled.velocities(), reference.velocities())


def test_a_wrong_body_layout_is_refused(monkeypatch):
    chipmunk.check_body_layout()
    monkeypatch.setattr(chipmunk, "ANGLE", chipmunk.ANGULAR_VELOCITY)
    with pytest.raises(RuntimeError, match="layout"):
        chipmunk.check_body_layout()


def test_a_space_whose_bodies_may_sleep_is_refused():
    world = SwarmWorld(1, 2)
    world.spaces[0].sleep_time_threshold = 1.0
    with pytest.raises(ValueError, match="sleep"):
        chipmunk.check_space(world.spaces[0])
