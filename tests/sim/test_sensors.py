import numpy as np

from helpers import random_swarm
from swarmcomm.sim import COLIAS, ir_readings


def reference_readings(positions, angles, arena_size, spec=COLIAS, samples=4000):
    """March along every beam in tiny steps; the first sample inside a disc or wall is the hit."""
    n_envs, n_agents, _ = positions.shape
    out = np.ones((n_envs, n_agents, spec.n_beams))
    for e in range(n_envs):
        for i in range(n_agents):
            for k, (beam, reach) in enumerate(zip(spec.beam_angles, spec.beam_ranges, strict=True)):
                u = np.array([np.cos(angles[e, i] + beam), np.sin(angles[e, i] + beam)])
                t = np.linspace(0.0, reach, samples)
                pts = positions[e, i] + (spec.radius + t)[:, None] * u
                others = np.delete(positions[e], i, axis=0)
                inside = (np.linalg.norm(pts[:, None] - others[None], axis=-1) < spec.radius).any(1)
                inside |= (pts < 0).any(1) | (pts > arena_size).any(1)
                if inside.any():
                    out[e, i, k] = t[np.argmax(inside)] / reach
    return out


def test_readings_match_ray_marching(rng):
    positions, angles = random_swarm(rng, n_envs=3, n_agents=10, size=0.5)
    positions += 0.03
    fast = ir_readings(positions, angles, arena_size=0.56)
    slow = reference_readings(positions, angles, arena_size=0.56)
    np.testing.assert_allclose(fast, slow, atol=2e-3)


def test_free_robot_reads_one_and_wall_ahead_reads_its_distance():
    positions = np.array([[[0.5, 0.5], [0.95, 0.5]]])
    angles = np.array([[np.pi / 2, 0.0]])  # robot 1 faces the right wall, 3 cm from its surface
    readings = ir_readings(positions, angles, arena_size=1.0)
    assert np.all(readings[0, 0] == 1.0)
    front_short = 1  # short beams at -30, 0, +30 degrees
    np.testing.assert_allclose(readings[0, 1, front_short], 0.03 / COLIAS.short_beam_range)
    long_front = 3  # first long beam points straight ahead
    np.testing.assert_allclose(readings[0, 1, long_front], 0.03 / COLIAS.long_beam_range)


def test_robot_straight_ahead_is_seen_at_its_surface():
    positions = np.array([[[0.5, 0.5], [0.6, 0.5]]])  # 10 cm apart -> 6 cm between surfaces
    angles = np.array([[0.0, 0.0]])
    readings = ir_readings(positions, angles, arena_size=1.0)
    np.testing.assert_allclose(readings[0, 0, 3], 0.06 / COLIAS.long_beam_range)
    assert readings[0, 0, 1] == 1.0  # beyond the 5 cm short range
    assert readings[0, 1, 3] == 1.0  # robot 1 looks away
    np.testing.assert_allclose(readings[0, 1, 6], 0.06 / COLIAS.long_beam_range)  # its 180° beam
