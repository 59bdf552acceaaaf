"""The written-out Jacobian of a supported history network over whole trajectories.

`TrajectoryJacobian` linearizes `HistoryNet.forward_trajectories` once, at fixed trajectories,
and then gives ``J v`` and ``J^T u`` by matrix products layer by layer, without autograd's
graph: TRPO's surrogate gradient and Fisher-vector products, and the value fit's gradients, are
made of them (`swarmcomm.learn.accelerate.backend`). It reads the layers from the network's
modules (`history_stages`), so it exists only for networks `supports` accepts.
"""

from typing import NamedTuple

import torch
import torch.nn.functional as F

from swarmcomm.learn.accelerate.forward import run_split_stage, run_stage
from swarmcomm.learn.accelerate.products import product
from swarmcomm.learn.accelerate.sparse_inputs import SplitRows, split_rows
from swarmcomm.learn.accelerate.stages import Stage, history_stages
from swarmcomm.learn.models.history import HistoryNet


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

    def __init__(self, net: HistoryNet, pairs: torch.Tensor) -> None:
        self.history = net.history
        self.steps, self.trajectories, pair_dim = pairs.shape
        encoder, head = history_stages(net)
        with torch.no_grad():
            rows = torch.cat([pairs.reshape(-1, pair_dim), pairs.new_zeros(1, pair_dim)])
            embedded, self.encoder = _LinearizedStages.of(
                encoder, net.standardize(rows), sparse_input=True
            )
            outputs, self.head = _LinearizedStages.of(head, self._windows(embedded))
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
        split = split_rows(x) if sparse_input else None
        outputs = [x.new_empty(x.shape[0], stage.weight.shape[0]) for stage in stages]
        for rows in _row_pieces(x.shape[0], x.device):
            h = x[rows]
            for k, (stage, out) in enumerate(zip(stages, outputs, strict=True)):
                if k == 0 and split is not None:
                    h = run_split_stage(stage, split.rows(rows.start, rows.stop), out[rows])
                else:
                    h = run_stage(stage, h, out=out[rows])
        weights = [stage.weight.detach() for stage in stages]
        is_tanh = [stage.tanh for stage in stages]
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
