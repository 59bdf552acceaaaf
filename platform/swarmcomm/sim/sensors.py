"""IR proximity sensors: ray casts against the other robots and the arena walls, in numpy."""

import numpy as np

from swarmcomm.sim.neighbors import Pairs, find_pairs, segment_min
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
    beam_dir = angles[..., None] + spec.beam_angles  # [E, N, B] world angle
    cos, sin = np.cos(beam_dir), np.sin(beam_dir)
    hit = _wall_hit_distance(positions, cos, sin, arena_size)
    robot_hit = _robot_hit_distance(
        pairs, cos.reshape(-1, spec.n_beams), sin.reshape(-1, spec.n_beams), spec.radius
    )
    hit = np.minimum(hit, robot_hit.reshape(n_envs, n_agents, -1))
    free = hit - spec.radius  # from the surface
    return np.clip(free / spec.beam_ranges, 0.0, 1.0)


def _wall_hit_distance(
    positions: np.ndarray, cos: np.ndarray, sin: np.ndarray, arena_size: float
) -> np.ndarray:
    """Distance from the centre along each beam to the arena boundary, ``[E, N, B]``."""
    x = positions[..., 0:1]
    y = positions[..., 1:2]
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(cos > 0, (arena_size - x) / cos, np.where(cos < 0, -x / cos, np.inf))
        ty = np.where(sin > 0, (arena_size - y) / sin, np.where(sin < 0, -y / sin, np.inf))
    return np.minimum(tx, ty)


def _robot_hit_distance(
    pairs: Pairs, cos: np.ndarray, sin: np.ndarray, radius: float
) -> np.ndarray:
    """Distance from each robot's centre along each beam to the nearest other robot's disc.

    Args:
        cos, sin: beam directions per robot, ``[n_robots, B]``.
    Returns:
        ``[n_robots, B]``, ``inf`` where no robot lies on the beam.
    """
    a = pairs.first
    along = pairs.offset[:, 0:1] * cos[a] + pairs.offset[:, 1:2] * sin[a]  # [P, B]
    across2 = pairs.distance[:, None] ** 2 - along**2
    half_chord2 = radius * radius - across2
    hit = (along > 0) & (half_chord2 >= 0)
    entry = np.where(hit, along - np.sqrt(np.maximum(half_chord2, 0.0)), np.inf)
    return segment_min(entry, a, pairs.n_robots, np.inf)
