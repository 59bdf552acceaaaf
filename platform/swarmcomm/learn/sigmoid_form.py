"""Tanh layers evaluated through sigmoids: the same function, about twice as fast on a CPU.

``tanh(z) = 2 sigmoid(2 z) - 1`` exactly. A network of tanh layers keeps each hidden layer as
``s = sigmoid(2 z)`` instead of ``y = tanh(z)`` and folds the ``2 s - 1`` into the next affine
layer: ``W y + b = (2 W) s + (b - W 1)``. Doubling is exact in floating point, so the layers'
parameters stay those of the tanh network (checkpoints and the paper's architecture are
unchanged). What rounds differently: the folded bias ``b - W 1``, the activations (``s`` near
1/2 holds ``y`` near 0 to an absolute, not a relative, precision) and the weights' gradients
(``2 delta s - delta`` instead of ``delta y``). On the CPU torch's tanh costs about 3.5 ns an
element and sigmoid about 1 ns, and tanh was half of a forward pass of the history networks.
Autograd differentiates this form as usual, twice included (TRPO's Fisher-vector products).

The networks use it only where `swarmcomm.learn.policy.SIGMOID_FORM_ON_CPU` is set, which it is
not by default: trained with it, history-8 policies ended systematically higher than with the
tanh layers, so the rounding changes what is learnt.
"""

import torch
import torch.nn.functional as F
from torch import nn


def folded(
    layer: nn.Linear, from_sigmoid: bool, scale: float = 1.0
) -> tuple[torch.Tensor, torch.Tensor]:
    """The weight and bias of ``scale * layer(y)`` as a map of ``x``, where ``y`` is ``x`` itself
    or, with ``from_sigmoid``, the tanh activations ``2 x - 1`` of the sigmoid form ``x``."""
    weight, bias = layer.weight, layer.bias
    if from_sigmoid:  # W (2 x - 1) + b = 2 W x + (b - W 1)
        return (2 * scale) * weight, scale * (bias - weight.sum(dim=1))
    if scale != 1.0:
        return scale * weight, scale * bias
    return weight, bias


def affine(x: torch.Tensor, layer: nn.Linear, from_sigmoid: bool, scale: float = 1.0):
    """``scale * layer(y)`` (``y`` as in `folded`)."""
    return F.linear(x, *folded(layer, from_sigmoid, scale))


def tanh_layer(x: torch.Tensor, layer: nn.Linear, from_sigmoid: bool) -> torch.Tensor:
    """``tanh(layer(y))`` in sigmoid form, ``sigmoid(2 layer(y))`` (``y`` as in `affine`)."""
    return torch.sigmoid(affine(x, layer, from_sigmoid, scale=2.0))


def to_tanh(s: torch.Tensor) -> torch.Tensor:
    """The tanh activations ``2 s - 1`` of a sigmoid-form layer output."""
    return 2 * s - 1
