"""The network registry: which module a run's policy and value are made of, by name.

A network is a plain `torch.nn.Module` mapping a robot's history window ``[..., H, D]`` to
``[..., out_dim]``; the policy puts a Gaussian with a state-independent log-std on its outputs
(``out_dim`` = the two wheel means), the value reads its one output. A module may also define
``forward_trajectories(pairs [T, B, D]) -> [T, B, out_dim]`` (every step of whole trajectories,
as `HistoryNet` does it, encoding each pair once); one without it is run on every step's window.

A network is registered with a builder that takes a `NetworkShape`::

    from swarmcomm.learn.models import NetworkShape, register_network

    @register_network("history-gelu", "the paper's network with GELU activations")
    def history_gelu(shape: NetworkShape) -> nn.Module:
        return HistoryNet(**shape.sizes(), activation=nn.GELU)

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

DEFAULT_NETWORK = "history"


@dataclass(frozen=True)
class NetworkShape:
    """What a network is built for: the window's ``history`` pairs of ``pair_dim`` values,
    ``out_dim`` outputs, and the run's layer sizes (`swarmcomm.learn.TrainConfig`)."""

    history: int
    pair_dim: int
    out_dim: int
    pair_hidden: int = 128
    pair_embedding: int = 16
    head_hidden: int = 64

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


Builder = Callable[[NetworkShape], "nn.Module"]


@dataclass(frozen=True)
class Network:
    """A registered network: its name, one line for ``platform list``, and its builder (a
    callable, or the ``"module:function"`` path of one, imported on first use)."""

    name: str
    description: str
    builder: Builder | str

    def build(self, shape: NetworkShape) -> "nn.Module":
        builder = self.builder
        if isinstance(builder, str):
            module, _, function = builder.partition(":")
            builder = getattr(importlib.import_module(module), function)
        return builder(shape)


def _as_network(item: object) -> Network | None:
    return item if isinstance(item, Network) else None


NETWORKS: Registry[Network] = Registry("network", "swarmcomm.networks", _as_network)


def register_network(name: str, description: str) -> Callable[[Builder], Builder]:
    """Decorator: register ``builder`` as the network ``name``."""

    def register(builder: Builder) -> Builder:
        NETWORKS.register(name, Network(name, description, builder))
        return builder

    return register


def get_network(name: str) -> Network:
    """The network ``name`` (ValueError naming the registered ones if unknown)."""
    return NETWORKS.lookup(name)


def build_network(name: str, shape: NetworkShape) -> "nn.Module":
    return get_network(name).build(shape)


_BUILTIN = "swarmcomm.learn.models.builtin"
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
):
    NETWORKS.register(_network.name, _network)
