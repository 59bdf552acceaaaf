"""IR proximity sensors: ray casts against the other robots and the arena walls, compiled."""

import numpy as np
from numba import njit

from swarmcomm.sim.neighbors import Pairs, find_pairs
from swarmcomm.sim.robot import COLIAS, RobotSpec


def ir_readings(
    positions: np.ndarray,
    angles: np.ndarray,
    arena_size: float,
    spec: RobotSpec = COLIAS,
    pairs: Pairs | None = None,
) -> np.ndarray:
    """Normalized distance along each IR beam to the nearest robot or wall.

    A beam starts at the robot's surface and points at ``spec.beam_angles`` in the robot frame
    (counter-clockwise from the heading). The reading is the free distance along the beam
    divided by the beam's range, clipped to [0, 1]: 0 = touching, 1 = nothing in range.

    Args:
        positions: ``[n_envs, n_agents, 2]`` metres, inside the square ``[0, arena_size]^2``.
        angles: ``[n_envs, n_agents]`` headings in radians.
        arena_size: side of the square arena in metres.
        pairs: neighbour pairs with cutoff >= ``spec.sensing_reach`` (found when omitted).
    Returns:
        ``[n_envs, n_agents, n_beams]`` float64.
    """
    n_envs, n_agents, _ = positions.shape
    if pairs is None:
        pairs = find_pairs(positions, spec.sensing_reach)
    readings = np.empty((n_envs * n_agents, spec.n_beams))
    _beam_readings(
        np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2),
        np.ascontiguousarray(angles, dtype=np.float64).reshape(-1),
        float(arena_size),
        spec.beam_angles,
        spec.beam_ranges,
        spec.radius,
        pairs.first,
        pairs.offset,
        pairs.distance,
        readings,
    )
    return readings.reshape(n_envs, n_agents, spec.n_beams)


@njit(cache=True, error_model="numpy")  # numpy's: x / 0 is inf, not an exception
def _beam_readings(
    positions, angles, arena_size, beam_angles, beam_ranges, radius, first, offset, distance, out
):
    """`ir_readings` for robots ``[R]`` and pairs ``[P]`` into ``out`` ``[R, B]``, robot by robot:
    the distance from the centre along each beam to the nearer of the arena boundary and the
    first other robot's disc, then the reading of the free distance from the surface."""
    n_robots, n_beams = out.shape
    beam_cos, beam_sin = np.cos(beam_angles), np.sin(beam_angles)
    heading_cos, heading_sin = np.cos(angles), np.sin(angles)
    for r in range(n_robots):
        x, y = positions[r, 0], positions[r, 1]
        for b in range(n_beams):  # beam directions in world coordinates by angle addition
            cos = heading_cos[r] * beam_cos[b] - heading_sin[r] * beam_sin[b]
            sin = heading_sin[r] * beam_cos[b] + heading_cos[r] * beam_sin[b]
            inv_cos, inv_sin = 1.0 / cos, 1.0 / sin  # +-inf for beams parallel to a wall
            # Of the two walls across each axis, the one ahead gives the positive distance.
            tx = max((arena_size - x) * inv_cos, -x * inv_cos)
            ty = max((arena_size - y) * inv_sin, -y * inv_sin)
            out[r, b] = min(tx, ty)
    for p in range(len(first)):  # the neighbour's disc, in the robot's frame
        a = first[p]
        ahead = offset[p, 0] * heading_cos[a] + offset[p, 1] * heading_sin[a]
        left = offset[p, 1] * heading_cos[a] - offset[p, 0] * heading_sin[a]
        for b in range(n_beams):
            along = ahead * beam_cos[b] + left * beam_sin[b]
            half_chord2 = radius * radius - distance[p] ** 2 + along**2
            if along > 0 and half_chord2 >= 0:
                out[a, b] = min(out[a, b], along - np.sqrt(half_chord2))
    for r in range(n_robots):
        for b in range(n_beams):
            out[r, b] = min(max((out[r, b] - radius) / beam_ranges[b], 0.0), 1.0)
