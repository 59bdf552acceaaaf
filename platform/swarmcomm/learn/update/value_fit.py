"""The value baseline's fit: Adam on the squared error of the standardized returns."""

import torch

from swarmcomm.learn.models.value import StandardizedValue
from swarmcomm.learn.update.backend import AUTOGRAD, UpdateBackend


def fit_value(
    value: StandardizedValue,
    optimizer: torch.optim.Optimizer,
    inputs: torch.Tensor,
    returns: torch.Tensor,
    epochs: int,
    minibatch: int,
    generator: torch.Generator | None = None,
    backend: UpdateBackend = AUTOGRAD,
) -> float:
    """Regress V on the returns with Adam over minibatches of whole trajectories.

    Args:
        inputs: ``[T, B, ...]`` what the value reads (robots' pairs ``[T, B, D]``, or arenas'
            global states ``[T, B, G]`` for a centralized critic); returns: ``[T, B]``;
            minibatch: samples per Adam step (rounded to whole trajectories).
    Returns:
        the mean squared error of the last epoch, in units of the returns squared.
    """
    steps, n = returns.shape
    per_batch = max(1, minibatch // steps)
    value.set_target_statistics(returns)
    targets = (returns - value.target_mean) / value.target_std
    epoch_loss = returns.new_zeros((), dtype=torch.float64)
    for _ in range(epochs):
        order = torch.randperm(n, generator=generator).to(returns.device)
        epoch_loss = returns.new_zeros((), dtype=torch.float64)  # on the device: no read-back
        for start in range(0, n, per_batch):
            index = order[start : start + per_batch]  # index_select: 5x the speed of [:, index]
            loss = backend.value_gradients(
                value, inputs.index_select(1, index), targets.index_select(1, index)
            )
            optimizer.step()
            epoch_loss += loss.double() * len(index)
    return float(epoch_loss / n) * float(value.target_std) ** 2


def explained_variance(predicted: torch.Tensor, target: torch.Tensor) -> float:
    """1 - Var[target - predicted] / Var[target] (1 is perfect, <= 0 is no better than a mean)."""
    var = target.var()
    if var == 0:
        return float("nan")
    return float(1 - (target - predicted).var() / var)
