"""IR proximity sensors: ray casts against the other robots and the arena walls, in numpy."""

import numpy as np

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
    # Beam directions in world coordinates by angle addition: [E, N, B].
    heading_cos, heading_sin = np.cos(angles)[..., None], np.sin(angles)[..., None]
    beam_cos, beam_sin = np.cos(spec.beam_angles), np.sin(spec.beam_angles)
    cos = heading_cos * beam_cos - heading_sin * beam_sin
    sin = heading_sin * beam_cos + heading_cos * beam_sin
    hit = _wall_hit_distance(positions, cos, sin, arena_size)
    robot_hit = _robot_hit_distance(
        pairs, heading_cos.reshape(-1), heading_sin.reshape(-1), spec.beam_angles, spec.radius
    )
    hit = np.minimum(hit, robot_hit.reshape(n_envs, n_agents, -1))
    free = hit - spec.radius  # from the surface
    reading = np.divide(free, spec.beam_ranges, out=free)
    return np.clip(reading, 0.0, 1.0, out=reading)


def _wall_hit_distance(
    positions: np.ndarray, cos: np.ndarray, sin: np.ndarray, arena_size: float
) -> np.ndarray:
    """Distance from the centre along each beam to the arena boundary, ``[E, N, B]``."""
    x = positions[..., 0:1]
    y = positions[..., 1:2]
    with np.errstate(divide="ignore"):
        inv_cos, inv_sin = 1.0 / cos, 1.0 / sin  # +-inf for beams parallel to a wall
    # Of the two walls across each axis, the one ahead gives the positive distance.
    tx = np.maximum((arena_size - x) * inv_cos, -x * inv_cos)
    ty = np.maximum((arena_size - y) * inv_sin, -y * inv_sin)
    return np.minimum(tx, ty)


def _robot_hit_distance(
    pairs: Pairs,
    heading_cos: np.ndarray,
    heading_sin: np.ndarray,
    beam_angles: np.ndarray,
    radius: float,
) -> np.ndarray:
    """Distance from each robot's centre along each beam to the nearest other robot's disc.

    Args:
        heading_cos, heading_sin: ``[n_robots]``; beam_angles: ``[B]`` in the robot frame.
    Returns:
        ``[n_robots, B]``, ``inf`` where no robot lies on the beam.
    """
    a = pairs.first
    hc, hs = heading_cos[a], heading_sin[a]
    ahead = pairs.offset[:, 0] * hc + pairs.offset[:, 1] * hs  # neighbour in the robot frame
    left = pairs.offset[:, 1] * hc - pairs.offset[:, 0] * hs
    along = ahead[:, None] * np.cos(beam_angles) + left[:, None] * np.sin(beam_angles)  # [P, B]
    half_chord2 = radius * radius - pairs.distance[:, None] ** 2 + along**2
    pair_index, beam = np.nonzero((along > 0) & (half_chord2 >= 0))  # few: beams are sparse
    entry = along[pair_index, beam] - np.sqrt(half_chord2[pair_index, beam])
    n_beams = len(beam_angles)
    hit = np.full(pairs.n_robots * n_beams, np.inf)
    np.minimum.at(hit, a[pair_index] * n_beams + beam, entry)
    return hit.reshape(pairs.n_robots, n_beams)
