"""The network registry: which module a run's policy and value are made of, by name.

A network is a plain `torch.nn.Module` mapping a robot's history window ``[..., H, D]`` to
``[..., out_dim]``; the policy puts a Gaussian with a state-independent log-std on its outputs
(``out_dim`` = the two wheel means), the value reads its one output. A module may also define
``forward_trajectories(pairs [T, B, D]) -> [T, B, out_dim]`` (every step of whole trajectories,
as `HistoryNet` does it, encoding each pair once); one without it is run on every step's window.

A network is registered with a builder that takes a `NetworkShape` and the network's own
options, each declared once (`NetworkOption`: its default and what it means); a run sets them
with ``network_options`` (`swarmcomm.learn.TrainConfig`), checked against the declaration::

    from swarmcomm.learn.models import NetworkOption, NetworkShape, register_network

    @register_network(
        "history-gelu",
        "the paper's network with GELU activations",
        options=(NetworkOption("layer_norm", False, "a LayerNorm before each GELU"),),
    )
    def history_gelu(shape: NetworkShape, layer_norm: bool) -> nn.Module:
        return HistoryNet(**shape.sizes(), activation=nn.GELU, layer_norm=layer_norm)

The built-in networks are declared here by the dotted path of their builder, so that reading
a config or listing the networks does not import torch; a user's package adds more through the
``swarmcomm.networks`` entry-point group (see `swarmcomm.plugins`), or an experiment file's
``imports``.
"""

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from swarmcomm.plugins import Registry

if TYPE_CHECKING:
    from torch import nn

    from swarmcomm.protocols.registry import SetLayout  # (importing it loads the simulator)

DEFAULT_NETWORK = "history"
VECTOR, SET = "vector", "set"  # what a network reads of a pair


@dataclass(frozen=True)
class NetworkShape:
    """What a network is built for: the window's ``history`` pairs of ``pair_dim`` values,
    ``out_dim`` outputs, the run's layer sizes (`swarmcomm.learn.TrainConfig`) and, for a
    neighbour-set protocol, where its rows lie in a pair (a `SetLayout` whose ``own`` counts
    the previous action and IR readings too; None for a fixed vector)."""

    history: int
    pair_dim: int
    out_dim: int
    pair_hidden: int = 128
    pair_embedding: int = 16
    head_hidden: int = 64
    neighbours: "SetLayout | None" = None

    def sizes(self) -> dict[str, int]:
        """The fields as keyword arguments of `HistoryNet`."""
        return {
            "history": self.history,
            "pair_dim": self.pair_dim,
            "out_dim": self.out_dim,
            "pair_hidden": self.pair_hidden,
            "pair_embedding": self.pair_embedding,
            "head_hidden": self.head_hidden,
        }


Builder = Callable[..., "nn.Module"]  # (shape: NetworkShape, **options) -> module
OptionValue = bool | int | float | str


@dataclass(frozen=True)
class NetworkOption:
    """One option a network takes: its name, its default (whose type a value must have; an
    integer is taken for a float) and what it means, for ``platform list``."""

    name: str
    default: OptionValue
    doc: str

    def check(self, value: object, network: str) -> OptionValue:
        kind = type(self.default)
        if kind is float and type(value) is int:
            return float(value)
        if type(value) is not kind:
            raise ValueError(
                f"network_options.{self.name} of network {network!r} must be a "
                f"{kind.__name__} ({self.doc}), got {value!r}"
            )
        return value


@dataclass(frozen=True)
class Network:
    """A registered network: its name, one line for ``platform list``, its builder (a
    callable, or the ``"module:function"`` path of one, imported on first use) and the options
    the builder takes."""

    name: str
    description: str
    builder: Builder | str
    options: tuple[NetworkOption, ...] = ()
    inputs: str = VECTOR  # VECTOR: reads a pair whole, any protocol; SET: neighbour rows

    def resolve(self, given: dict[str, object]) -> dict[str, OptionValue]:
        """Every option's value: ``given`` (checked: known names, the defaults' types) over the
        defaults (ValueError naming the option and the allowed ones)."""
        declared = {option.name: option for option in self.options}
        unknown = sorted(set(given) - set(declared))
        if unknown:
            allowed = ", ".join(declared) or "none"
            raise ValueError(
                f"network {self.name!r} has no option(s) {unknown}; its options: {allowed}"
            )
        return {
            name: option.check(given[name], self.name) if name in given else option.default
            for name, option in declared.items()
        }

    def build(self, shape: NetworkShape, options: dict[str, object] | None = None) -> "nn.Module":
        if self.inputs == SET and shape.neighbours is None:
            raise ValueError(f"network {self.name!r} reads neighbour sets: {fitting(self.name)}")
        builder = self.builder
        if isinstance(builder, str):
            module, _, function = builder.partition(":")
            builder = getattr(importlib.import_module(module), function)
        return builder(shape, **self.resolve(options or {}))


def _as_network(item: object) -> Network | None:
    return item if isinstance(item, Network) else None


NETWORKS: Registry[Network] = Registry("network", "swarmcomm.networks", _as_network)


def register_network(
    name: str,
    description: str,
    options: tuple[NetworkOption, ...] = (),
    inputs: str = VECTOR,
) -> Callable[[Builder], Builder]:
    """Decorator: register ``builder`` as the network ``name``, taking ``options``; a network
    with ``inputs = SET`` reads the neighbour rows of a set protocol (`SetLayout`)."""
    if inputs not in (VECTOR, SET):
        raise ValueError(f"network {name!r}: inputs must be {VECTOR!r} or {SET!r}, got {inputs!r}")

    def register(builder: Builder) -> Builder:
        NETWORKS.register(name, Network(name, description, builder, tuple(options), inputs))
        return builder

    return register


def fitting(network: str) -> str:
    """One line: the protocols a set network fits (every protocol fits a vector network)."""
    from swarmcomm.protocols import available_protocols

    sets = [name for name, protocol in available_protocols().items() if protocol.is_set]
    return f"it fits the neighbour-set protocols ({', '.join(sets)}), not a histogram's vector"


def check_fit(network: str, protocol: str) -> None:
    """ValueError in one line when ``network`` cannot read ``protocol``'s observations (a set
    network on a histogram protocol), listing the protocols it fits. A vector network fits
    every protocol, so only a set network's check looks the protocol up (which loads the
    simulator's modules)."""
    if get_network(network).inputs != SET:
        return
    from swarmcomm.protocols import get_protocol

    if not get_protocol(protocol).is_set:
        raise ValueError(
            f"network {network!r} cannot read protocol {protocol!r}: {fitting(network)}"
        )


def get_network(name: str) -> Network:
    """The network ``name`` (ValueError naming the registered ones if unknown)."""
    return NETWORKS.lookup(name)


def build_network(
    name: str, shape: NetworkShape, options: dict[str, object] | None = None
) -> "nn.Module":
    return get_network(name).build(shape, options)


_BUILTIN = "swarmcomm.learn.models.builtin"
_MEAN_EMBEDDING = "swarmcomm.learn.models.mean_embedding"
for _network in (
    Network(
        DEFAULT_NETWORK,
        "the paper's: shared pair layers 128, 16 units, head 64; tanh",
        f"{_BUILTIN}:history",
    ),
    Network("history-relu", "the paper's with ReLU in place of every tanh", f"{_BUILTIN}:relu"),
    Network(
        "history-layernorm",
        "the paper's with a LayerNorm after each hidden layer's affine map",
        f"{_BUILTIN}:layernorm",
    ),
    Network(
        "history-concat",
        "the paper's widths on the concatenated window: no weight sharing between its pairs",
        f"{_BUILTIN}:concatenated",
    ),
    Network(
        "me-nn",
        "mean embedding of the neighbour rows through a learned feature map (JMLR 2019)",
        f"{_MEAN_EMBEDDING}:me_nn",
        (
            NetworkOption("hidden", 64, "units of each of the feature map's ReLU layers"),
            NetworkOption("layers", 1, "ReLU layers of the feature map (the authors' code: 1)"),
        ),
        SET,
    ),
    Network(
        "me-rbf",
        "mean embedding of the neighbour rows through fixed RBFs over distance and bearing",
        f"{_MEAN_EMBEDDING}:me_rbf",
        (
            NetworkOption("distance_centres", 5, "RBF centres over [0, radius]"),
            NetworkOption("bearing_centres", 8, "RBF centres around the robot"),
        ),
        SET,
    ),
    Network(
        "concat-k",
        "the k nearest neighbours' rows concatenated, zero-padded (the follow-up's baseline)",
        f"{_MEAN_EMBEDDING}:concat_k",
        (NetworkOption("k", 6, "neighbours read, nearest first"),),
        SET,
    ),
):
    NETWORKS.register(_network.name, _network)
