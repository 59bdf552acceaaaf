"""A network of its own: the whole history window, flattened, through an MLP with SiLU.

Unlike the paper's network it shares no weights between the window's pairs. It is any
`nn.Module` mapping windows ``[..., H, D]`` to ``[..., out_dim]``: nothing else is asked of it.
The update's accelerators do not know it (`swarmcomm.learn.supports` says why), so
``update_backend = "auto"`` trains it by autograd.
"""

from torch import nn

from swarmcomm.learn.models import NetworkShape, register_network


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


@register_network("window-mlp", "the whole window through an MLP (SiLU), no weight sharing")
def window_mlp(shape: NetworkShape) -> nn.Module:
    return WindowMLP(shape, hidden=shape.head_hidden)
