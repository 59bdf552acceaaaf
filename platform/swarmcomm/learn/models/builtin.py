"""The built-in networks' builders (registered by path in `swarmcomm.learn.models.registry`)."""

from torch import nn

from swarmcomm.learn.models.history import HistoryNet
from swarmcomm.learn.models.registry import NetworkShape


def history(shape: NetworkShape) -> HistoryNet:
    """The paper's network: tanh after every hidden layer."""
    return HistoryNet(**shape.sizes())


def relu(shape: NetworkShape) -> HistoryNet:
    """The paper's network with ReLU in place of every tanh."""
    return HistoryNet(**shape.sizes(), activation=nn.ReLU)


def layernorm(shape: NetworkShape) -> HistoryNet:
    """The paper's network with a LayerNorm between each hidden layer's map and its tanh."""
    return HistoryNet(**shape.sizes(), layer_norm=True)
