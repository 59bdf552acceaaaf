"""The paper's weight-sharing history policy (Section 3.2, Figure 2) and a value network.

Input: a robot's history window ``[..., history, pair_dim]`` of (previous action, observation)
pairs. Every pair goes through the *same* two layers (``pair_dim -> pair_hidden ->
pair_embedding``, tanh); the ``history`` embeddings are concatenated and a third hidden layer
(``history * pair_embedding -> head_hidden``, tanh) feeds a linear output. The policy outputs the
means of the two wheel actions of a Gaussian with a state-independent log-std; the value network
has the same shape with its own parameters and one output. One parameter set serves every robot,
so the parameter count does not depend on the swarm size, and robots are treated alike.

Optionally (a departure from the paper, ``obs_norm``) each pair is standardized with running
statistics held as buffers (identity by default) before the shared layers. `CentralValueNet` is
the other departure: a value of the arena's global state instead of a robot's history.

The layers are ``nn.Sequential`` stacks of ``Linear`` and ``Tanh``, evaluated as they are on
every device, but that the history networks' tanh on the CPU is `swarmcomm.learn.tanh`'s
compiled kernel (4x torch's on an AMD EPYC with AVX-512; the same values to float rounding).
"""

import math
from collections.abc import Callable
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import nn

from swarmcomm.learn.products import product
from swarmcomm.learn.sparse_inputs import SplitRows, split_rows
from swarmcomm.learn.tanh import linear_tanh, tanh

PIECE_SAMPLES = 4096
"""Samples per piece of a forward pass over whole trajectories without autograd."""


class Stage(NamedTuple):
    """One affine map ``x W^T + b`` and the activation after it (None: none)."""

    weight: torch.Tensor
    bias: torch.Tensor
    activation: Callable[[torch.Tensor], torch.Tensor] | None


def run_stages(stages: list[Stage], x: torch.Tensor) -> torch.Tensor:
    for stage in stages:
        x = run_stage(stage, x)
    return x


def run_stage(stage: Stage, x: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """One stage on ``x`` ``[..., in]``; a tanh stage as one `linear_tanh`. ``out`` (for ``x``
    ``[n, in]`` without autograd) receives the result ``[n, out]`` instead of a new tensor."""
    weight, bias, activation = stage
    if activation is tanh:
        return linear_tanh(x, weight, bias, out=out)
    if out is not None and activation is None:
        return torch.addmm(bias, x, weight.t(), out=out)
    x = F.linear(x, weight, bias)
    x = x if activation is None else activation(x)
    return x if out is None else out.copy_(x)


class HistoryNet(nn.Module):
    """Weight-shared pair encoder + concatenation + head: ``[..., H, D] -> [..., out_dim]``."""

    def __init__(
        self,
        history: int,
        pair_dim: int,
        out_dim: int,
        pair_hidden: int = 128,
        pair_embedding: int = 16,
        head_hidden: int = 64,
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
            nn.Linear(pair_dim, pair_hidden),
            nn.Tanh(),
            nn.Linear(pair_hidden, pair_embedding),
            nn.Tanh(),
        )
        self.head = nn.Sequential(
            nn.Linear(history * pair_embedding, head_hidden),
            nn.Tanh(),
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

    def encode(self, pairs: torch.Tensor) -> torch.Tensor:
        """The shared pair layers ``[..., D] -> [..., E]`` (after the input standardization)."""
        return run_stages(self.encoder_stages(), self.standardize(pairs))

    def encoder_stages(self) -> list[Stage]:
        """The shared pair layers: ``D -> pair_hidden -> pair_embedding``, tanh after each."""
        first, second = self.pair_encoder[0], self.pair_encoder[2]
        return [
            Stage(first.weight, first.bias, tanh),
            Stage(second.weight, second.bias, tanh),
        ]

    def head_stages(self) -> list[Stage]:
        """The head on concatenated embeddings: ``H * E -> head_hidden`` (tanh) ``-> out``."""
        hidden, out = self.head[0], self.head[2]
        return [Stage(hidden.weight, hidden.bias, tanh), Stage(out.weight, out.bias, None)]

    def standardize(self, pairs: torch.Tensor) -> torch.Tensor:
        """The input standardization (obs_norm); raw inputs, at no cost, without it."""
        if not self.standardizing:
            return pairs
        return ((pairs - self.input_mean) / self.input_std).clamp(-self.input_clip, self.input_clip)

    def _head(self, embedded: torch.Tensor) -> torch.Tensor:
        """The head on concatenated embeddings (from `encode`) ``[..., H * E] -> [..., out]``."""
        return run_stages(self.head_stages(), embedded)

    def forward(self, histories: torch.Tensor) -> torch.Tensor:
        embedded = self.encode(histories)  # [..., H, E]
        return self._head(embedded.flatten(start_dim=-2))

    def trajectory_jacobian(self, pairs: torch.Tensor) -> "TrajectoryJacobian":
        """`forward_trajectories`' Jacobian over the parameters at ``pairs`` ``[T, B, D]``."""
        return TrajectoryJacobian(self, pairs)

    def forward_trajectories(self, pairs: torch.Tensor) -> torch.Tensor:
        """The same outputs for every step of whole trajectories, encoding each pair once.

        A pair enters ``history`` consecutive windows, so encoding the ``T`` pairs of a
        trajectory once (instead of ``T x history`` window entries) divides the cost of the
        shared layers by ``history``. Without autograd the steps go through in pieces of about
        `PIECE_SAMPLES` samples, whose intermediate arrays stay in the CPU's caches; each
        output is computed as in one piece.

        Args:
            pairs: ``[T, B, D]``, the newest pair of every step's window, from episode start.
        Returns:
            ``[T, B, out_dim]``, equal to ``forward`` on the zero-padded windows.
        """
        steps, trajectories = pairs.shape[:2]
        piece = steps
        if not torch.is_grad_enabled():
            piece = max(1, PIECE_SAMPLES // max(1, trajectories))
        starts = range(0, steps, piece)
        encoder = self.encoder_stages()
        pieces = [_encode(encoder, self.standardize(pairs[t : t + piece])) for t in starts]
        embedded = _cat(pieces)  # [T, B, E]
        # The padding is expanded as a whole trajectory, then cut: autograd sums the weights'
        # gradients exactly as it always did.
        padding = self.encode(pairs.new_zeros(self.pair_dim)).expand_as(embedded)
        padded = torch.cat([padding[: self.history - 1], embedded])  # [T + H - 1, B, E]
        head = self.head_stages()
        outputs = []
        for t in starts:  # the windows of steps t.. are padded rows t.. to t.. + history - 1
            end = min(t + piece, steps)
            windows = [padded[t + k : end + k] for k in range(self.history)]  # oldest first
            outputs.append(run_stages(head, torch.cat(windows, dim=-1)))
        return _cat(outputs)


class TrajectoryJacobian:
    """The Jacobian ``J`` of `HistoryNet.forward_trajectories` with respect to the network's
    parameters, at their current values and fixed trajectories, as two products written out
    layer by layer: ``J v`` (forward mode) and ``J^T u`` (reverse mode).

    TRPO's surrogate gradient and Fisher-vector products need them, ten times and more per
    update on the same trajectories, and the value fit a ``J^T u`` per minibatch (the gradient
    of its squared error). The forward pass runs once, here, and keeps each layer's input and
    output (a tanh's slope is ``1 - y^2``); each product is then plain matrix products, without
    autograd's graph. Every pass goes through the rows in pieces of `JACOBIAN_ROWS` on the CPU,
    so that a piece's arrays stay in the core's caches from one layer to the next. The padding
    pair (a window's steps before the episode began) rides along as one extra row of the
    encoder's input.

    Tangents and cotangents are lists of tensors in the order of ``net.parameters()``
    (pair encoder, then head; weight then bias).

    Attributes:
        outputs: ``[T, B, out]``, `HistoryNet.forward_trajectories` at ``pairs``.
    """

    def __init__(self, net: "HistoryNet", pairs: torch.Tensor) -> None:
        self.history = net.history
        self.steps, self.trajectories, pair_dim = pairs.shape
        with torch.no_grad():
            rows = torch.cat([pairs.reshape(-1, pair_dim), pairs.new_zeros(1, pair_dim)])
            embedded, self.encoder = _LinearizedStages.of(
                net.encoder_stages(), net.standardize(rows), sparse_input=True
            )
            outputs, self.head = _LinearizedStages.of(net.head_stages(), self._windows(embedded))
        self.outputs = outputs.view(self.steps, self.trajectories, -1)

    def _windows(self, rows: torch.Tensor) -> torch.Tensor:
        """Encoder outputs ``[T * B + 1, E]`` (the padding's last) -> windows ``[T * B, H * E]``."""
        steps, trajectories, history = self.steps, self.trajectories, self.history
        main = rows[:-1].view(steps, trajectories, -1)
        padding = rows[-1:].expand(history - 1, trajectories, -1)
        padded = torch.cat([padding, main])  # [T + H - 1, B, E]
        windows = torch.cat([padded[k : k + steps] for k in range(history)], dim=-1)
        return windows.reshape(steps * trajectories, -1)

    def _windows_transposed(self, windows: torch.Tensor) -> torch.Tensor:
        """The adjoint of `_windows`: cotangents of windows -> of the encoder's outputs."""
        steps, trajectories, history = self.steps, self.trajectories, self.history
        parts = windows.view(steps, trajectories, history, -1)
        padded = windows.new_zeros(steps + history - 1, trajectories, parts.shape[-1])
        for k in range(history):
            padded[k : k + steps] += parts[:, :, k]
        padding = padded[: history - 1].sum((0, 1)).unsqueeze(0)
        return torch.cat([padded[history - 1 :].reshape(steps * trajectories, -1), padding])

    @torch.no_grad()
    def jvp(self, tangents: list[torch.Tensor]) -> torch.Tensor:
        """``J v``: the outputs' change ``[T, B, out]`` along parameter tangents ``v``."""
        n_encoder = 2 * len(self.encoder.inputs)
        embedded = self.encoder.push(tangents[:n_encoder])
        outputs = self.head.push(tangents[n_encoder:], self._windows(embedded))
        return outputs.view(self.steps, self.trajectories, -1)

    @torch.no_grad()
    def vjp(self, cotangent: torch.Tensor) -> list[torch.Tensor]:
        """``J^T u`` for output cotangents ``u`` ``[T, B, out]``, per parameter."""
        head_grads, windows = self.head.pull(cotangent.reshape(-1, cotangent.shape[-1]))
        encoder_grads, _ = self.encoder.pull(self._windows_transposed(windows), need_input=False)
        return encoder_grads + head_grads


JACOBIAN_ROWS = 4096
"""Rows per piece of `TrajectoryJacobian`'s passes on the CPU. A piece's arrays (2 MB for a
128-wide layer) stay in the processor's caches from one layer to the next, where the batch's
whole arrays (40 MB) went to memory and back at every operation; smaller pieces lose more to
the products' fixed costs than they gain (measured: 512 rows were slower than whole arrays,
4096 the fastest of 512 to 16384 rows)."""


def _row_pieces(n: int, device: torch.device) -> list[slice]:
    """``n`` rows in pieces of `JACOBIAN_ROWS` on the CPU; one piece on other devices, where
    every operation is a kernel launch."""
    rows = JACOBIAN_ROWS if device.type == "cpu" else max(n, 1)
    return [slice(start, min(start + rows, n)) for start in range(0, n, rows)]


class _LinearizedStages(NamedTuple):
    """A stack of `Stage`s linearized at one input ``[n, in]``: each stage's input and output
    ``[n, out_k]`` (a tanh's slope being ``1 - y^2``), its weight and whether it ends in a
    tanh. Every pass goes through the rows piece by piece (`_row_pieces`), all stages on one
    piece before the next. An input that is mostly zeros (`split_rows`: the pairs' neighbour
    histograms) is also held as `SplitRows`, through which the first stage's products go."""

    inputs: list[torch.Tensor]
    outputs: list[torch.Tensor]
    weights: list[torch.Tensor]
    tanh: list[bool]
    split_input: SplitRows | None

    @staticmethod
    def of(
        stages: list[Stage], x: torch.Tensor, sparse_input: bool = False
    ) -> tuple[torch.Tensor, "_LinearizedStages"]:
        """The stages' output ``[n, out]`` on ``x`` ``[n, in]``, and their linearization there
        (``sparse_input``: try ``x`` as `SplitRows`)."""
        for stage in stages:
            if stage.activation not in (None, tanh):
                raise NotImplementedError(f"no Jacobian for the activation {stage.activation}")
        split = split_rows(x) if sparse_input else None
        outputs = [x.new_empty(x.shape[0], stage.weight.shape[0]) for stage in stages]
        for rows in _row_pieces(x.shape[0], x.device):
            h = x[rows]
            for k, (stage, out) in enumerate(zip(stages, outputs, strict=True)):
                if k == 0 and split is not None:
                    h = _run_split_stage(stage, split.rows(rows.start, rows.stop), out[rows])
                else:
                    h = run_stage(stage, h, out=out[rows])
        weights = [stage.weight.detach() for stage in stages]
        is_tanh = [stage.activation is tanh for stage in stages]
        linearized = _LinearizedStages([x, *outputs[:-1]], outputs, weights, is_tanh, split)
        return outputs[-1], linearized

    def push(self, tangents: list[torch.Tensor], dx: torch.Tensor | None = None) -> torch.Tensor:
        """Forward mode: the output's tangent ``[n, out]`` for weight and bias tangents
        (alternating) and the input's tangent ``dx`` ``[n, in]`` (None: the input is fixed)."""
        n = self.inputs[0].shape[0]
        result = self.inputs[0].new_empty(n, self.weights[-1].shape[0])
        for rows in _row_pieces(n, result.device):
            d = None if dx is None else dx[rows]
            for k, weight in enumerate(self.weights):
                if k == 0 and self.split_input is not None:
                    piece = self.split_input.rows(rows.start, rows.stop)
                    dz = piece.linear(tangents[0], tangents[1])
                else:
                    dz = F.linear(self.inputs[k][rows], tangents[2 * k], tangents[2 * k + 1])
                if d is not None:
                    dz = dz.addmm_(d, weight.t())
                d = dz
                if self.tanh[k]:
                    d = _times_tanh_slope(dz, self.outputs[k][rows], in_place=True)
            result[rows] = d
        return result

    def pull(
        self, cotangent: torch.Tensor, need_input: bool = True
    ) -> tuple[list[torch.Tensor], torch.Tensor | None]:
        """Reverse mode: weight and bias cotangents (alternating, first stage first) for the
        output's ``cotangent`` ``[n, out]``, and the input's ``[n, in]`` (None without
        ``need_input``). Each parameter's cotangent is summed piece by piece."""
        n = cotangent.shape[0]
        weight_grads = [torch.zeros_like(weight) for weight in self.weights]
        bias_grads = [weight.new_zeros(weight.shape[0]) for weight in self.weights]
        split = self.split_input
        first_grad_t = (
            None
            if split is None
            else weight_grads[0].new_zeros(split.columns, self.weights[0].shape[0])
        )
        input_grad = cotangent.new_empty(n, self.weights[0].shape[1]) if need_input else None
        for rows in _row_pieces(n, cotangent.device):
            g, ours = cotangent[rows], False  # ours: an array of this pass, not the caller's
            for k in reversed(range(len(self.weights))):
                if self.tanh[k]:
                    g = _times_tanh_slope(g, self.outputs[k][rows], in_place=ours)
                if k == 0 and split is not None:
                    split.rows(rows.start, rows.stop).add_weight_gradient_t(first_grad_t, g)
                else:
                    _add_product_transposed(weight_grads[k], g, self.inputs[k][rows])
                bias_grads[k].add_(g.sum(0))
                if k > 0 or need_input:
                    g, ours = product(g, self.weights[k]), True
            if input_grad is not None:
                input_grad[rows] = g
        if first_grad_t is not None:
            weight_grads[0] = first_grad_t.t().contiguous()
        grads = [grad for pair in zip(weight_grads, bias_grads, strict=True) for grad in pair]
        return grads, input_grad


def _times_tanh_slope(g: torch.Tensor, y: torch.Tensor, in_place: bool) -> torch.Tensor:
    """``g (1 - y^2)``: a cotangent or tangent ``g`` through a tanh whose outputs are ``y``
    (torch's ``tanh_backward``). ``in_place`` writes it over ``g``, an array just computed and
    still in the caches, where a new one would come from memory."""
    if in_place:
        return torch.ops.aten.tanh_backward.grad_input(g, y, grad_input=g)
    return torch.ops.aten.tanh_backward(g, y)


def _encode(stages: list[Stage], x: torch.Tensor) -> torch.Tensor:
    """`run_stages` on ``x`` ``[..., in]``, the first stage through `SplitRows` when ``x`` is
    mostly zeros (`split_rows`) and no gradient is wanted: the same floats."""
    rows = x.reshape(-1, x.shape[-1])
    split = None if torch.is_grad_enabled() else split_rows(rows)
    if split is None:
        return run_stages(stages, x)
    first = stages[0]
    h = _run_split_stage(first, split, rows.new_empty(rows.shape[0], first.weight.shape[0]))
    return run_stages(stages[1:], h).view(*x.shape[:-1], -1)


def _run_split_stage(stage: Stage, x: SplitRows, out: torch.Tensor) -> torch.Tensor:
    """`run_stage` on an input held as `SplitRows`: the same floats, into ``out``."""
    weight, bias, activation = stage
    return x.linear(weight, bias, out=out, with_tanh=activation is tanh)


def _add_product_transposed(total: torch.Tensor, g: torch.Tensor, x: torch.Tensor) -> None:
    """``total += g^T x`` for ``g`` ``[n, out]``, ``x`` ``[n, in]`` (a weight's gradient).

    MKL takes such a long, thin contraction fastest when its result is wide: for a layer that
    widens (``in < out``, e.g. the 43 inputs to 128 units) as ``(x^T g)^T``, 1.6x faster than
    ``g^T x``; for one that narrows, as ``g^T x``.
    """
    if x.shape[1] < g.shape[1]:
        total.t().addmm_(x.t(), g)
    else:
        total.addmm_(g.t(), x)


def _cat(pieces: list[torch.Tensor]) -> torch.Tensor:
    """Pieces of trajectories joined along the steps (one piece as it is: no copy)."""
    return pieces[0] if len(pieces) == 1 else torch.cat(pieces)


class EpisodeActor:
    """A policy's action means step by step through one batch of episodes, for collection.

    `HistoryNet.forward` on every step's windows re-encodes the ``history - 1`` older pairs of
    each window, which earlier steps encoded already. This keeps each window's older
    embeddings, so a step encodes only the newest pairs. The means are those of
    `HistoryNet.forward` (the same float operations, row by row). Make one per batch of
    episodes and call it at every step, in order: the first call encodes whole windows, each
    later one only the newest pairs.
    """

    def __init__(self, net: HistoryNet) -> None:
        self.net = net
        self.encoder, self.head = net.encoder_stages(), net.head_stages()
        self.embedded: torch.Tensor | None = None  # [..., H, E] the current windows

    @torch.no_grad()
    def mean_action(self, windows: torch.Tensor) -> torch.Tensor:
        """``[..., H, D]`` this step's windows -> ``[..., out_dim]``."""
        if self.embedded is None:
            self.embedded = run_stages(self.encoder, self.net.standardize(windows))
        else:
            newest = run_stages(self.encoder, self.net.standardize(windows[..., -1, :]))
            self.embedded = torch.cat([self.embedded[..., 1:, :], newest.unsqueeze(-2)], dim=-2)
        return run_stages(self.head, self.embedded.flatten(start_dim=-2))


class HistoryPolicy(nn.Module):
    """Gaussian policy over the two wheel commands."""

    def __init__(
        self,
        history: int,
        pair_dim: int,
        act_dim: int = 2,
        pair_hidden: int = 128,
        pair_embedding: int = 16,
        head_hidden: int = 64,
        init_log_std: float = -0.5,
    ) -> None:
        super().__init__()
        self.net = HistoryNet(history, pair_dim, act_dim, pair_hidden, pair_embedding, head_hidden)
        with torch.no_grad():  # small initial means, as is usual for policy-gradient methods
            self.net.head[-1].weight.mul_(0.01)
            self.net.head[-1].bias.zero_()
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))

    def forward(self, histories: torch.Tensor) -> torch.distributions.Normal:
        """Action distribution for ``[..., H, D]`` histories (batch shape ``[...]``, event 2)."""
        mean = self.net(histories)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))

    def mean_action(self, histories: torch.Tensor) -> torch.Tensor:
        return self.net(histories)

    def trajectory_distribution(self, pairs: torch.Tensor) -> torch.distributions.Normal:
        """`forward` for whole trajectories ``[T, B, D]`` (`HistoryNet.forward_trajectories`).

        Unvalidated: the update builds it on every line-search step, and checking the
        parameters (and every ``log_prob``'s sample) would make the host wait for the device
        each time. A non-finite mean surfaces as a non-finite loss, which the line search
        rejects, or as non-finite parameters, which the trainer reports.
        """
        return self.distribution_of(self.net.forward_trajectories(pairs))

    def distribution_of(self, mean: torch.Tensor) -> torch.distributions.Normal:
        """The action distribution for the network's outputs ``mean`` ``[..., 2]``."""
        # In memory, not a broadcast view: the update takes logs and quotients of the scale
        # element by element, and a log over a stride-0 view ran ten times slower than over
        # memory (the same floats either way, and the same gradients).
        scale = self.log_std.exp().expand_as(mean).contiguous()
        return torch.distributions.Normal(mean, scale, validate_args=False)


class StandardizedValue(nn.Module):
    """A value network that predicts returns standardized.

    Returns are large (hundreds for the edge task), so ``V = net(x) * target_std + target_mean``,
    the statistics being those of the latest batch of returns it was fitted to (buffers, saved
    with the state dict). Subclasses define `normalized` (one input) and
    `normalized_trajectories` (whole trajectories ``[T, B, ...] -> [T, B]``).
    """

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("target_mean", torch.zeros(()))
        self.register_buffer("target_std", torch.ones(()))

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self._denormalize(self.normalized(inputs))

    def trajectories(self, inputs: torch.Tensor) -> torch.Tensor:
        """V for whole trajectories ``[T, B, ...] -> [T, B]``."""
        return self._denormalize(self.normalized_trajectories(inputs))

    def regression_gradients(self, inputs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """Set every parameter's ``.grad`` to the gradient of the mean squared error of
        `normalized_trajectories` on ``inputs`` against ``targets`` ``[T, B]``, by autograd;
        returns that error (0-dim, detached)."""
        loss = ((self.normalized_trajectories(inputs) - targets) ** 2).mean()
        self.zero_grad()
        loss.backward()
        return loss.detach()

    def set_target_statistics(self, returns: torch.Tensor) -> None:
        self.target_mean.copy_(returns.mean())
        self.target_std.copy_(returns.std().clamp_min(1e-6))

    def _denormalize(self, output: torch.Tensor) -> torch.Tensor:
        return output * self.target_std + self.target_mean


class ValueNet(StandardizedValue):
    """State-value estimate ``V(h)`` of a robot's history, ``[..., H, D] -> [...]``."""

    def __init__(
        self,
        history: int,
        pair_dim: int,
        pair_hidden: int = 128,
        pair_embedding: int = 16,
        head_hidden: int = 64,
    ) -> None:
        super().__init__()
        self.net = HistoryNet(history, pair_dim, 1, pair_hidden, pair_embedding, head_hidden)

    def normalized(self, histories: torch.Tensor) -> torch.Tensor:
        return self.net(histories).squeeze(-1)

    def normalized_trajectories(self, pairs: torch.Tensor) -> torch.Tensor:
        """The standardized prediction the network is trained on, ``[T, B, D] -> [T, B]``."""
        return self.net.forward_trajectories(pairs).squeeze(-1)

    def regression_gradients(self, pairs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """`StandardizedValue.regression_gradients` through the network's written-out Jacobian
        (`TrajectoryJacobian`: ``J^T`` of the error's gradient), without autograd."""
        jacobian = self.net.trajectory_jacobian(pairs)
        residual = jacobian.outputs.squeeze(-1) - targets  # [T, B]
        grads = jacobian.vjp(residual.mul(2 / residual.numel()).unsqueeze(-1))
        for param, grad in zip(self.net.parameters(), grads, strict=True):
            param.grad = grad
        return (residual * residual).mean()


class CentralValueNet(StandardizedValue):
    """A centralized critic: ``V(s)`` of an arena's global state ``[..., G] -> [...]``.

    The state is `SwarmEnv.global_state` (every robot's pose, the points, the shortest paths).
    All robots of an arena share its reward, so they share this value; the policy stays
    decentralized and never sees ``s``.
    """

    def __init__(self, state_dim: int, hidden: int = 128, head_hidden: int = 64) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(state_dim, hidden),
            nn.Tanh(),
            nn.Linear(hidden, head_hidden),
            nn.Tanh(),
            nn.Linear(head_hidden, 1),
        )

    def normalized(self, states: torch.Tensor) -> torch.Tensor:
        return self.net(states).squeeze(-1)

    def normalized_trajectories(self, states: torch.Tensor) -> torch.Tensor:
        return self.normalized(states)


def log_prob(dist: torch.distributions.Normal, actions: torch.Tensor) -> torch.Tensor:
    """Joint log-density of the wheel actions, summed over the action dimension."""
    return dist.log_prob(actions).sum(-1)
