"""The accelerated forward passes of a supported history network, without autograd.

The same layers as the network's own forward, read from its modules at each call
(`history_stages`), evaluated with the compiled tanh (`swarmcomm.learn.accelerate.tanh`: each
layer's bias added in the tanh's pass) and, for whole trajectories, the first layer's
products on mostly-zero inputs by `SplitRows`. The outputs equal the network's own to float
rounding (the tanh's, about 0.1 % of elements one ulp apart).
"""

import torch
import torch.nn.functional as F

from swarmcomm.learn.accelerate.sparse_inputs import SplitRows, split_rows
from swarmcomm.learn.accelerate.stages import Stage, history_stages
from swarmcomm.learn.accelerate.tanh import linear_tanh
from swarmcomm.learn.models.history import (
    HistoryNet,
    IncrementalActor,
    join_pieces,
    trajectory_pieces,
    window_pieces,
)


def run_stages(stages: list[Stage], x: torch.Tensor) -> torch.Tensor:
    for stage in stages:
        x = run_stage(stage, x)
    return x


def run_stage(stage: Stage, x: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """One stage on ``x`` ``[..., in]``; a tanh stage as one `linear_tanh`. ``out`` (for ``x``
    ``[n, in]`` without autograd) receives the result ``[n, out]`` instead of a new tensor."""
    weight, bias, tanh = stage
    if tanh:
        return linear_tanh(x, weight, bias, out=out)
    if out is not None:
        return torch.addmm(bias, x, weight.t(), out=out)
    return F.linear(x, weight, bias)


def run_split_stage(stage: Stage, x: SplitRows, out: torch.Tensor) -> torch.Tensor:
    """`run_stage` on an input held as `SplitRows`: the same floats, into ``out``."""
    weight, bias, tanh = stage
    return x.linear(weight, bias, out=out, with_tanh=tanh)


@torch.no_grad()
def forward(net: HistoryNet, histories: torch.Tensor) -> torch.Tensor:
    """``net(histories)`` ``[..., H, D] -> [..., out]``."""
    encoder, head = history_stages(net)
    embedded = run_stages(encoder, net.standardize(histories))
    return run_stages(head, embedded.flatten(start_dim=-2))


@torch.no_grad()
def forward_trajectories(net: HistoryNet, pairs: torch.Tensor) -> torch.Tensor:
    """``net.forward_trajectories(pairs)`` ``[T, B, D] -> [T, B, out]``, in the same pieces."""
    starts, piece = trajectory_pieces(pairs)
    encoder, head = history_stages(net)
    pieces = [_encode(encoder, net.standardize(pairs[t : t + piece])) for t in starts]
    embedded = join_pieces(pieces)  # [T, B, E]
    padding = run_stages(encoder, net.standardize(pairs.new_zeros(net.pair_dim)))
    windows = window_pieces(embedded, padding, net.history, starts, piece)
    return join_pieces([run_stages(head, w) for w in windows])


def _encode(stages: list[Stage], x: torch.Tensor) -> torch.Tensor:
    """`run_stages` on ``x`` ``[..., in]``, the first stage through `SplitRows` when ``x`` is
    mostly zeros (`split_rows`): the same floats."""
    rows = x.reshape(-1, x.shape[-1])
    split = split_rows(rows)
    if split is None:
        return run_stages(stages, x)
    first = stages[0]
    h = run_split_stage(first, split, rows.new_empty(rows.shape[0], first.weight.shape[0]))
    return run_stages(stages[1:], h).view(*x.shape[:-1], -1)


def episode_actor(net: HistoryNet) -> IncrementalActor:
    """`IncrementalActor` on the accelerated layers: the means of `forward`, step by step."""
    encoder, head = history_stages(net)
    return IncrementalActor(
        net,
        encode=lambda pairs: run_stages(encoder, net.standardize(pairs)),
        head=lambda embedded: run_stages(head, embedded),
    )
