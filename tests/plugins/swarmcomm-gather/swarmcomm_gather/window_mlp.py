"""A network of its own: the whole history window, flattened, through an MLP with SiLU.

Unlike the paper's network it shares no weights between the window's pairs. It is any
`nn.Module` mapping windows ``[..., H, D]`` to ``[..., out_dim]``: nothing else is asked of it.
Its one option, ``hidden``, is declared with it: ``network_options = { hidden = 128 }`` in an
experiment file, ``--network-options hidden=128`` on ``platform train``.
The update's accelerators do not know it (`swarmcomm.learn.supports` says why), so
``update_backend = "auto"`` trains it by autograd.
"""

from torch import nn

from swarmcomm.learn.models import NetworkOption, NetworkShape, register_network


class WindowMLP(nn.Module):
    """``[..., H, D] -> [..., H * D] -> hidden -> hidden -> [..., out_dim]``, SiLU between."""

    def __init__(self, shape: NetworkShape, hidden: int = 64) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            nn.Flatten(start_dim=-2),
            nn.Linear(shape.history * shape.pair_dim, hidden),
            nn.SiLU(),
            nn.Linear(hidden, hidden),
            nn.SiLU(),
            nn.Linear(hidden, shape.out_dim),
        )

    def forward(self, windows):
        return self.layers(windows)


@register_network(
    "window-mlp",
    "the whole window through an MLP (SiLU), no weight sharing",
    options=(NetworkOption("hidden", 64, "units of each of the two hidden layers"),),
)
def window_mlp(shape: NetworkShape, hidden: int) -> nn.Module:
    return WindowMLP(shape, hidden)
