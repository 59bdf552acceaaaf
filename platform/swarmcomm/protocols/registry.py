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
    """Communication radius (m), histogram resolution and the neighbour sets' rows, shared by
    all protocols."""

    radius: float = 0.2
    n_distance: int = 4
    n_bearing: int = 8
    max_neighbours: int = 32

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ValueError(f"radius must be > 0 (metres), got {self.radius}")
        for name in ("n_distance", "n_bearing", "max_neighbours"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    @property
    def n_cells(self) -> int:
        return self.n_distance * self.n_bearing


FeatureFn = Callable[[Scene, HistogramConfig], np.ndarray]


@dataclass(frozen=True)
class SetLayout:
    """How a neighbour-set protocol lays out its features: ``own`` values of the robot itself,
    then ``rows`` rows of ``row_dim`` values, one per neighbour (nearest first, zeros past the
    last), then ``rows`` mask values (1 for a neighbour, 0 for padding)."""

    own: int
    rows: int
    row_dim: int

    @property
    def size(self) -> int:
        return self.own + self.rows * (self.row_dim + 1)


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
        layout: for a neighbour-set protocol, its `SetLayout` for a config (what a set network
            reads); None for a fixed vector (a histogram), which any network reads whole.
    """

    name: str
    description: str
    size: Callable[[HistogramConfig], int]
    features: FeatureFn
    points: int = 0
    layout: Callable[[HistogramConfig], SetLayout] | None = None

    @property
    def is_set(self) -> bool:
        return self.layout is not None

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
    name: str,
    description: str,
    size: Callable[[HistogramConfig], int] | None = None,
    points: int = 0,
    layout: Callable[[HistogramConfig], SetLayout] | None = None,
) -> Callable[[FeatureFn], FeatureFn]:
    """Decorator: register the decorated feature function as protocol ``name``; a neighbour-set
    protocol gives its ``layout`` (its size is the layout's)."""
    if size is None:
        if layout is None:
            raise ValueError(f"protocol {name!r}: give its size or its layout")
        size = lambda config: layout(config).size  # noqa: E731

    def register(features: FeatureFn) -> FeatureFn:
        register_protocol(Protocol(name, description, size, features, points, layout))
        return features

    return register


def get_protocol(name: str) -> Protocol:
    """The protocol ``name``, built-in or from an installed plugin."""
    return PROTOCOLS.lookup(name)


def available_protocols() -> Registry[Protocol]:
    """Every registered protocol by name, the plugins' included."""
    return PROTOCOLS
