"""The paper's weight-sharing history network (Section 3.2, Figure 2), as a plain module.

Input: a robot's history window ``[..., history, pair_dim]`` of (previous action, observation)
pairs. Every pair goes through the *same* layers (``pair_encoder``: ``pair_dim -> pair_hidden
-> pair_embedding``); the ``history`` embeddings are concatenated and the ``head`` (``history *
pair_embedding -> head_hidden -> out_dim``) maps them to the outputs. One parameter set serves
every robot, so the parameter count does not depend on the swarm size, and robots are treated
alike. The paper's activations are tanh; the variants registered beside it (`swarmcomm.learn.
models`) swap them or add a LayerNorm. Whatever the stacks hold, `forward` and
`forward_trajectories` run them as they are: the modules are the network.

Optionally (a departure from the paper, ``obs_norm``) each pair is standardized with running
statistics held as buffers (identity by default) before the shared layers.
"""

import math
from collections.abc import Callable

import torch
from torch import nn

PIECE_SAMPLES = 4096
"""Samples per piece of a forward pass over whole trajectories without autograd."""

Activation = Callable[[], nn.Module]


def hidden_layer(inputs: int, units: int, activation: Activation, layer_norm: bool) -> list:
    """``Linear(inputs, units)``, a LayerNorm over the units if asked, then the activation."""
    norm = [nn.LayerNorm(units)] if layer_norm else []
    return [nn.Linear(inputs, units), *norm, activation()]


class PairwiseWindowNet(nn.Module):
    """A history network that maps each pair of the window alone, with the same weights
    (``encode``: ``[..., D] -> [..., E]``), and the window's ``history`` encodings concatenated
    with ``head`` (``[..., H * E] -> [..., out_dim]``). Its forward pass, its pass over whole
    trajectories (each pair encoded once) and the collection's `IncrementalActor` follow from
    those two. Subclasses set ``history``, ``pair_dim`` and ``head`` and define ``encode``.
    """

    history: int
    pair_dim: int
    head: nn.Module

    def encode(self, pairs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def forward(self, histories: torch.Tensor) -> torch.Tensor:
        embedded = self.encode(histories)  # [..., H, E]
        return self.head(embedded.flatten(start_dim=-2))

    def forward_trajectories(self, pairs: torch.Tensor) -> torch.Tensor:
        """The same outputs for every step of whole trajectories, encoding each pair once.

        A pair enters ``history`` consecutive windows, so encoding the ``T`` pairs of a
        trajectory once (instead of ``T x history`` window entries) divides the cost of the
        shared layers by ``history``. Without autograd the steps go through in pieces of about
        `PIECE_SAMPLES` samples, whose intermediate arrays stay in the CPU's caches; the
        stacks act row by row, so each output is computed as in one piece.

        Args:
            pairs: ``[T, B, D]``, the newest pair of every step's window, from episode start.
        Returns:
            ``[T, B, out_dim]``, equal to ``forward`` on the zero-padded windows.
        """
        starts, piece = trajectory_pieces(pairs)
        embedded = join_pieces([self.encode(pairs[t : t + piece]) for t in starts])  # [T, B, E]
        padding = self.encode(pairs.new_zeros(self.pair_dim))
        windows = window_pieces(embedded, padding, self.history, starts, piece)
        return join_pieces([self.head(w) for w in windows])


class HistoryNet(PairwiseWindowNet):
    """Weight-shared pair encoder + concatenation + head: ``[..., H, D] -> [..., out_dim]``.

    ``pair_encoder`` and ``head`` are `nn.Sequential` stacks acting on the last dimension, row
    by row; edit them freely (the update's accelerators check what they hold before they
    take over, `swarmcomm.learn.accelerate.supports`).
    """

    def __init__(
        self,
        history: int,
        pair_dim: int,
        out_dim: int,
        pair_hidden: int = 128,
        pair_embedding: int = 16,
        head_hidden: int = 64,
        activation: Activation = nn.Tanh,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        self.history, self.pair_dim = history, pair_dim
        self.register_buffer("input_mean", torch.zeros(pair_dim))
        self.register_buffer("input_std", torch.ones(pair_dim))
        self.register_buffer("input_clip", torch.tensor(float("inf")))
        # Whether inputs are standardized, as a plain bool: a forward pass on a GPU must not
        # wait for the device to read a buffer. Kept in step with ``input_clip`` on loading.
        self.standardizing = False
        self.register_load_state_dict_post_hook(HistoryNet._sync_standardizing)
        self.pair_encoder = nn.Sequential(
            *hidden_layer(pair_dim, pair_hidden, activation, layer_norm),
            *hidden_layer(pair_hidden, pair_embedding, activation, layer_norm),
        )
        self.head = nn.Sequential(
            *hidden_layer(history * pair_embedding, head_hidden, activation, layer_norm),
            nn.Linear(head_hidden, out_dim),
        )

    def set_input_statistics(self, mean: torch.Tensor, std: torch.Tensor, clip: float) -> None:
        """Standardize pairs as ``clamp((pair - mean) / std, -clip, clip)`` from now on."""
        self.input_mean.copy_(mean)
        self.input_std.copy_(std)
        self.input_clip.fill_(clip)
        self.standardizing = math.isfinite(clip)

    @staticmethod
    def _sync_standardizing(module: "HistoryNet", incompatible_keys) -> None:
        module.standardizing = bool(torch.isfinite(module.input_clip))

    def standardize(self, pairs: torch.Tensor) -> torch.Tensor:
        """The input standardization (obs_norm); raw inputs, at no cost, without it."""
        if not self.standardizing:
            return pairs
        return ((pairs - self.input_mean) / self.input_std).clamp(-self.input_clip, self.input_clip)

    def encode(self, pairs: torch.Tensor) -> torch.Tensor:
        """The shared pair layers ``[..., D] -> [..., E]`` (after the input standardization)."""
        return self.pair_encoder(self.standardize(pairs))


def trajectory_pieces(pairs: torch.Tensor) -> tuple[range, int]:
    """The first steps of the pieces a forward pass over ``pairs`` ``[T, B, ...]`` goes
    through, and their length: one piece with autograd, about `PIECE_SAMPLES` samples without."""
    steps, trajectories = pairs.shape[:2]
    piece = steps
    if not torch.is_grad_enabled():
        piece = max(1, PIECE_SAMPLES // max(1, trajectories))
    return range(0, steps, piece), piece


def window_pieces(
    embedded: torch.Tensor, padding: torch.Tensor, history: int, starts: range, piece: int
) -> list[torch.Tensor]:
    """Every step's window of embeddings, concatenated oldest first, piece by piece.

    Args:
        embedded: ``[T, B, E]`` each step's newest pair, encoded; padding: ``[E]`` the zero
            pair's encoding (the window's steps before the episode began).
    Returns:
        for each piece starting at ``t`` in ``starts``: ``[min(piece, T - t), B, H * E]``.
    """
    steps = embedded.shape[0]
    # The padding is expanded as a whole trajectory, then cut: autograd sums the weights'
    # gradients exactly as it always did.
    padded = torch.cat([padding.expand_as(embedded)[: history - 1], embedded])  # [T + H - 1, B, E]
    windows = []
    for t in starts:  # the windows of steps t.. are padded rows t.. to t.. + history - 1
        end = min(t + piece, steps)
        windows.append(torch.cat([padded[t + k : end + k] for k in range(history)], dim=-1))
    return windows


def join_pieces(pieces: list[torch.Tensor]) -> torch.Tensor:
    """Pieces of trajectories joined along the steps (one piece as it is: no copy)."""
    return pieces[0] if len(pieces) == 1 else torch.cat(pieces)


class IncrementalActor:
    """A history network's outputs step by step through one batch of episodes, for collection.

    ``net`` on every step's windows re-encodes the ``history - 1`` older pairs of each window,
    which earlier steps encoded already. This keeps each window's older embeddings, so a step
    encodes only the newest pairs; the stacks act row by row, so the outputs are ``net``'s.
    Make one per batch of episodes and call it at every step, in order.

    ``encode`` (``[..., D] -> [..., E]``) and ``head`` (``[..., H * E] -> [..., out]``) default to
    the network's own modules; an accelerator passes its own evaluation of the same layers.
    """

    def __init__(
        self,
        net: PairwiseWindowNet,
        encode: Callable[[torch.Tensor], torch.Tensor] | None = None,
        head: Callable[[torch.Tensor], torch.Tensor] | None = None,
    ) -> None:
        self.encode = encode or net.encode
        self.head = head or net.head
        self.embedded: torch.Tensor | None = None  # [..., H, E] the current windows

    @torch.no_grad()
    def mean_action(self, windows: torch.Tensor) -> torch.Tensor:
        """``[..., H, D]`` this step's windows -> ``[..., out_dim]``."""
        if self.embedded is None:
            self.embedded = self.encode(windows)
        else:
            newest = self.encode(windows[..., -1, :])
            self.embedded = torch.cat([self.embedded[..., 1:, :], newest.unsqueeze(-2)], dim=-2)
        return self.head(self.embedded.flatten(start_dim=-2))
