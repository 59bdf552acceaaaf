"""The protocol registry: a name -> `Protocol` (its feature function and size). No feature code.

Every protocol is a module of its own that registers itself with the `protocol` decorator::

    from swarmcomm.protocols import HistogramConfig, protocol
    from swarmcomm.sim.scene import Scene

    @protocol("nearest", "distance and bearing of the nearest neighbour", size=lambda config: 3)
    def nearest(scene: Scene, config: HistogramConfig) -> np.ndarray:  # [n_envs * n_agents, 3]
        ...

The built-in modules are imported by `swarmcomm.protocols`; a user's package adds more through the
``swarmcomm.protocols`` entry-point group (see `swarmcomm.plugins.Registry`), loaded before the
first lookup.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swarmcomm.plugins import Registry
from swarmcomm.sim.scene import Scene


@dataclass(frozen=True)
class HistogramConfig:
    """Communication radius (m) and histogram resolution shared by all protocols."""

    radius: float = 0.2
    n_distance: int = 4
    n_bearing: int = 8

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ValueError(f"radius must be > 0 (metres), got {self.radius}")
        for name in ("n_distance", "n_bearing"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    @property
    def n_cells(self) -> int:
        return self.n_distance * self.n_bearing


FeatureFn = Callable[[Scene, HistogramConfig], np.ndarray]


@dataclass(frozen=True)
class Protocol:
    """An observation protocol.

    Attributes:
        name: registry key, e.g. ``"2d"``.
        description: one line for ``platform list``.
        size: number of features (IR readings excluded) for a histogram config; it must not
            depend on the number of robots.
        features: ``(scene, config) -> [n_envs * n_agents, size]``, robot-major rows.
        points: how many points of interest it reads (0: none); only a task with exactly
            that many points can use it.
    """

    name: str
    description: str
    size: Callable[[HistogramConfig], int]
    features: FeatureFn
    points: int = 0

    @property
    def needs_points(self) -> bool:
        return self.points > 0


PROTOCOLS: Registry[Protocol] = Registry(
    "protocol",
    "swarmcomm.protocols",
    coerce=lambda loaded: loaded if isinstance(loaded, Protocol) else None,
)


def register_protocol(protocol: Protocol) -> Protocol:
    """Add ``protocol`` under its name; a name is registered once."""
    return PROTOCOLS.register(protocol.name, protocol)


def protocol(
    name: str, description: str, size: Callable[[HistogramConfig], int], points: int = 0
) -> Callable[[FeatureFn], FeatureFn]:
    """Decorator: register the decorated feature function as protocol ``name``."""

    def register(features: FeatureFn) -> FeatureFn:
        register_protocol(Protocol(name, description, size, features, points))
        return features

    return register


def get_protocol(name: str) -> Protocol:
    """The protocol ``name``, built-in or from an installed plugin."""
    return PROTOCOLS.lookup(name)


def available_protocols() -> Registry[Protocol]:
    """Every registered protocol by name, the plugins' included."""
    return PROTOCOLS
