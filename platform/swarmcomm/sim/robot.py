"""Constants of the Colias-like robot, in SI units.

Sources: the paper (Hüttenrauch, Šošić, Neumann, ANTS 2018, Section 4.1) models its agents on
the Colias micro robot (Arvin et al., "Colias: An autonomous micro robot for swarm robotic
applications", IJARS 2014): a 4 cm disc with two wheels, top speed about 0.35 m/s, short-range
IR proximity sensors across the front and long-range IR sensors around the body. Where neither
gives a number (mass, wheel base, friction, beam layout), the value is our assumption and is
marked as such.
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class RobotSpec:
    """Physical and sensing constants of one robot.

    Motion model: each wheel pushes the body forward with a force in
    ``[-max_wheel_force, max_wheel_force]`` applied ``wheel_base / 2`` to the left or right of
    the centre. Linear damping sets the top speed (both wheels at full force), rotational damping
    the top turning rate (wheels at opposite full force), and Coulomb friction across the wheels
    stops sideways sliding unless the robot is pushed harder than ``lateral_friction * g``.
    """

    radius: float = 0.02  # m; Colias diameter 4 cm (Arvin et al. 2014)
    mass: float = 0.02  # kg; assumed (a ~20 g micro robot)
    top_speed: float = 0.35  # m/s; Colias top speed (Arvin et al. 2014)
    wheel_base: float = 0.035  # m; assumed distance between the wheels
    speed_time_constant: float = 0.05  # s; assumed: 95 % of top speed after 0.15 s
    lateral_friction: float = 1.0  # assumed Coulomb coefficient across the wheels
    contact_friction: float = 0.2  # assumed body-body and body-wall friction
    short_beam_angles_deg: tuple[float, ...] = (-30.0, 0.0, 30.0)  # front IR proximity
    short_beam_range: float = 0.05  # m, from the body surface
    long_beam_angles_deg: tuple[float, ...] = (0.0, 60.0, 120.0, 180.0, 240.0, 300.0)
    long_beam_range: float = 0.2  # m, from the body surface
    gravity: float = field(default=9.81, repr=False)  # m/s^2, for lateral friction

    @property
    def linear_damping(self) -> float:
        """Linear damping coefficient c in N s/m (force = -c v)."""
        return self.mass / self.speed_time_constant

    @property
    def max_wheel_force(self) -> float:
        """Force per wheel in N such that both wheels at full force give the top speed."""
        return 0.5 * self.linear_damping * self.top_speed

    @property
    def moment(self) -> float:
        """Moment of inertia of a uniform disc in kg m^2."""
        return 0.5 * self.mass * self.radius**2

    @property
    def top_turn_rate(self) -> float:
        """Turning rate in rad/s with the wheels at opposite full force (differential drive)."""
        return 2.0 * self.top_speed / self.wheel_base

    @property
    def angular_damping(self) -> float:
        """Rotational damping coefficient in N m s (torque = -c omega)."""
        max_torque = 2.0 * self.max_wheel_force * 0.5 * self.wheel_base
        return max_torque / self.top_turn_rate

    @property
    def beam_angles(self) -> np.ndarray:
        """Beam directions in the robot frame, radians, shape ``[n_beams]`` (short, then long)."""
        degrees = self.short_beam_angles_deg + self.long_beam_angles_deg
        return np.deg2rad(np.asarray(degrees, dtype=np.float64))

    @property
    def beam_ranges(self) -> np.ndarray:
        """Range of each beam from the body surface in metres, shape ``[n_beams]``."""
        short = [self.short_beam_range] * len(self.short_beam_angles_deg)
        long = [self.long_beam_range] * len(self.long_beam_angles_deg)
        return np.asarray(short + long, dtype=np.float64)

    @property
    def n_beams(self) -> int:
        return len(self.short_beam_angles_deg) + len(self.long_beam_angles_deg)

    @property
    def sensing_reach(self) -> float:
        """Largest centre-to-centre distance at which a beam can see another robot, in m."""
        return float(self.beam_ranges.max()) + 2.0 * self.radius


COLIAS = RobotSpec()
