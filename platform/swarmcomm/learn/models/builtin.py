"""The built-in networks' builders (registered by path in `swarmcomm.learn.models.registry`)."""

from torch import nn

from swarmcomm.learn.models.history import HistoryNet
from swarmcomm.learn.models.registry import NetworkShape


class ConcatenatedHistoryNet(nn.Module):
    """The paper's layer widths without weight sharing: the window's ``H`` pairs concatenated,
    ``[..., H, D] -> [..., H * D] -> H * pair_hidden -> H * pair_embedding -> head_hidden ->
    out_dim``, tanh after every hidden layer. Each of the first two layers has as many units as
    the shared layers give all pairs together, but every unit reads every pair, so their
    weights grow with ``H`` squared where the shared layers' do not grow at all."""

    def __init__(self, shape: NetworkShape) -> None:
        super().__init__()
        h = shape.history
        self.layers = nn.Sequential(
            nn.Flatten(start_dim=-2),
            nn.Linear(h * shape.pair_dim, h * shape.pair_hidden),
            nn.Tanh(),
            nn.Linear(h * shape.pair_hidden, h * shape.pair_embedding),
            nn.Tanh(),
            nn.Linear(h * shape.pair_embedding, shape.head_hidden),
            nn.Tanh(),
            nn.Linear(shape.head_hidden, shape.out_dim),
        )

    def forward(self, windows):
        return self.layers(windows)


def history(shape: NetworkShape) -> HistoryNet:
    """The paper's network: tanh after every hidden layer."""
    return HistoryNet(**shape.sizes())


def relu(shape: NetworkShape) -> HistoryNet:
    """The paper's network with ReLU in place of every tanh."""
    return HistoryNet(**shape.sizes(), activation=nn.ReLU)


def layernorm(shape: NetworkShape) -> HistoryNet:
    """The paper's network with a LayerNorm between each hidden layer's map and its tanh."""
    return HistoryNet(**shape.sizes(), layer_norm=True)


def concatenated(shape: NetworkShape) -> ConcatenatedHistoryNet:
    """The paper's widths on the concatenated window, no weight sharing."""
    return ConcatenatedHistoryNet(shape)
