"""Mean-embedding networks (Hüttenrauch, Šošić, Neumann, JMLR 2019) over neighbour sets.

Each pair of a robot's history window holds its own features and a set of neighbour rows with
a mask (`swarmcomm.protocols.neighbour_sets`; `SetLayout` says where). A pair is encoded as
the paper's network encodes it, but its neighbours first go through a feature map phi, row by
row, and are averaged under the mask (the set's empirical mean embedding, 0 for an empty set),
joined with the robot's own features and the share of rows in use:

    [own, mean_j phi(row_j), count / rows] -> pair_hidden -> pair_embedding   (tanh)

then the window's encodings are concatenated and the head maps them to the outputs, as in
`HistoryNet`. The mean does not depend on the neighbours' order or number, so one policy runs
at any swarm size. phi is

- ``me-nn``: a small network trained with the rest (the follow-up's best): ``layers`` ReLU
  layers of ``hidden`` units, one of 64 by default, as in the authors' public code;
- ``me-rbf``: fixed radial basis functions over distance and bearing (a soft 2-D histogram),
  each weighting the row's other features too (heading, shortest paths);
- ``concat-k`` (the follow-up's baseline) takes the ``k`` nearest rows and their mask as they
  are, concatenated, in place of the mean.

Reading the count is our choice (the authors' code computes the number of neighbours sensed
beside the mean); so is weighting the other features by the RBFs.
"""

import math

import torch
from torch import nn

from swarmcomm.learn.models.history import PairwiseWindowNet
from swarmcomm.learn.models.registry import NetworkShape
from swarmcomm.protocols.registry import SetLayout


class SetRows(nn.Module):
    """Splits pairs ``[..., D]`` into own features ``[..., own]``, rows ``[..., K, F]`` and the
    mask ``[..., K]`` as `SetLayout` lays them out."""

    def __init__(self, layout: SetLayout) -> None:
        super().__init__()
        self.layout = layout

    def forward(self, pairs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        own, rows, row_dim = self.layout.own, self.layout.rows, self.layout.row_dim
        flat = pairs[..., own : own + rows * row_dim]
        return pairs[..., :own], flat.unflatten(-1, (rows, row_dim)), pairs[..., -rows:]


class MeanEmbedding(nn.Module):
    """``[own, mean of phi over the masked rows, count / K]`` of each pair ``[..., D]``."""

    def __init__(self, layout: SetLayout, phi: nn.Module, phi_dim: int) -> None:
        super().__init__()
        self.split, self.phi = SetRows(layout), phi
        self.out_dim = layout.own + phi_dim + 1

    def forward(self, pairs: torch.Tensor) -> torch.Tensor:
        own, rows, mask = self.split(pairs)
        count = mask.sum(-1, keepdim=True)
        total = masked_sum(self.phi, rows, mask)
        return torch.cat([own, total / count.clamp(min=1.0), count / mask.shape[-1]], dim=-1)


def masked_sum(phi: nn.Module, rows: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``sum_j mask_j * phi(row_j)`` over each set ``[..., K, F] -> [..., E]``, phi run on the
    rows in use only: most of a set's ``K`` rows are padding (a robot sees a few neighbours),
    so this costs a fraction of phi over every row, with the same sums (and gradients) up to
    the order of the additions."""
    k, width = rows.shape[-2:]
    sets = rows.shape[:-2].numel()
    flat_mask = mask.reshape(-1)
    used = (flat_mask != 0).nonzero().squeeze(1)  # [V] rows in use
    # gathered from the pairs' memory (rows is a view into them): the V rows alone are copied
    chosen = rows.reshape(sets, k, width)[torch.div(used, k, rounding_mode="floor"), used % k]
    embedded = phi(chosen) * flat_mask.index_select(0, used)[:, None]
    total = embedded.new_zeros(sets, embedded.shape[-1]).index_add(
        0, torch.div(used, k, rounding_mode="floor"), embedded
    )
    return total.reshape(*rows.shape[:-2], embedded.shape[-1])


class NearestRows(nn.Module):
    """``[own, the k nearest rows flattened, their mask]`` of each pair (zeros past the last)."""

    def __init__(self, layout: SetLayout, k: int) -> None:
        super().__init__()
        if not 1 <= k <= layout.rows:
            raise ValueError(f"concat-k: k must be in 1..{layout.rows} (max_neighbours), got {k}")
        self.split, self.k = SetRows(layout), k
        self.out_dim = layout.own + k * (layout.row_dim + 1)

    def forward(self, pairs: torch.Tensor) -> torch.Tensor:
        own, rows, mask = self.split(pairs)
        mask = mask[..., : self.k]
        nearest = rows[..., : self.k, :] * mask.unsqueeze(-1)  # the padding read as zeros
        return torch.cat([own, nearest.flatten(start_dim=-2), mask], dim=-1)


class RadialBasis(nn.Module):
    """Fixed RBFs over a row's distance (its first value, distance / radius) and bearing (from
    its cos and sin), ``n_distance x n_bearing`` centres on a grid, each weighting ``[1, the
    row's other values]``: ``[..., K, F] -> [..., K, n_distance * n_bearing * (F - 2)]``."""

    def __init__(self, row_dim: int, n_distance: int, n_bearing: int) -> None:
        super().__init__()
        self.register_buffer("distance_centres", torch.linspace(0.0, 1.0, n_distance))
        centres = torch.arange(n_bearing) * (2 * math.pi / n_bearing) - math.pi
        self.register_buffer("bearing_centres", centres)
        self.distance_width = 1.0 / max(n_distance - 1, 1)
        self.bearing_width = 2 * math.pi / n_bearing
        self.out_dim = n_distance * n_bearing * (row_dim - 2)

    def forward(self, rows: torch.Tensor) -> torch.Tensor:
        distance, cos, sin = rows[..., 0:1], rows[..., 1:2], rows[..., 2:3]
        near = torch.exp(-0.5 * ((distance - self.distance_centres) / self.distance_width) ** 2)
        gap = torch.atan2(sin, cos) - self.bearing_centres
        gap = torch.remainder(gap + math.pi, 2 * math.pi) - math.pi  # on the circle
        around = torch.exp(-0.5 * (gap / self.bearing_width) ** 2)
        weights = (near.unsqueeze(-1) * around.unsqueeze(-2)).flatten(start_dim=-2)  # [.., K, C]
        values = torch.cat([torch.ones_like(distance), rows[..., 3:]], dim=-1)  # [..., K, F-2]
        return (weights.unsqueeze(-1) * values.unsqueeze(-2)).flatten(start_dim=-2)


class SetHistoryNet(PairwiseWindowNet):
    """A set encoding of every pair, then the paper's shared pair layers, concatenation and
    head: ``[..., H, D] -> [..., out_dim]``."""

    def __init__(self, shape: NetworkShape, reduce: nn.Module, reduced_dim: int) -> None:
        super().__init__()
        self.history, self.pair_dim = shape.history, shape.pair_dim
        self.reduce = reduce
        self.pair_encoder = nn.Sequential(
            nn.Linear(reduced_dim, shape.pair_hidden),
            nn.Tanh(),
            nn.Linear(shape.pair_hidden, shape.pair_embedding),
            nn.Tanh(),
        )
        self.head = nn.Sequential(
            nn.Linear(shape.history * shape.pair_embedding, shape.head_hidden),
            nn.Tanh(),
            nn.Linear(shape.head_hidden, shape.out_dim),
        )

    def encode(self, pairs: torch.Tensor) -> torch.Tensor:
        return self.pair_encoder(self.reduce(pairs))


def me_nn(shape: NetworkShape, hidden: int, layers: int) -> SetHistoryNet:
    """phi: ``row_dim -> hidden (-> hidden ...)``, ``layers`` ReLU layers, trained with the
    rest."""
    if layers < 1:
        raise ValueError(f"me-nn: layers must be >= 1, got {layers}")
    layout = shape.neighbours
    widths = [layout.row_dim] + [hidden] * layers
    phi = nn.Sequential(
        *(m for a, b in zip(widths, widths[1:], strict=False) for m in (nn.Linear(a, b), nn.ReLU()))
    )
    embedding = MeanEmbedding(layout, phi, hidden)
    return SetHistoryNet(shape, embedding, embedding.out_dim)


def me_rbf(shape: NetworkShape, distance_centres: int, bearing_centres: int) -> SetHistoryNet:
    """phi: fixed RBFs over distance and bearing (`RadialBasis`)."""
    layout = shape.neighbours
    phi = RadialBasis(layout.row_dim, distance_centres, bearing_centres)
    embedding = MeanEmbedding(layout, phi, phi.out_dim)
    return SetHistoryNet(shape, embedding, embedding.out_dim)


def concat_k(shape: NetworkShape, k: int) -> SetHistoryNet:
    """The ``k`` nearest rows concatenated (zero-padded), no mean."""
    nearest = NearestRows(shape.neighbours, k)
    return SetHistoryNet(shape, nearest, nearest.out_dim)
