"""Generalized advantage estimation over each robot's own trajectory."""

import torch


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    last_values: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and lambda-returns for fixed-length episodes that end by a time limit.

    Args:
        rewards: ``[T, ...]`` reward at each step (the global reward, broadcast to robots).
        values: ``[T, ...]`` V(h_t).
        last_values: ``[...]`` V of the history after the last step (bootstraps the truncation).
    Returns:
        advantages ``[T, ...]`` and returns ``advantages + values``.
    """
    steps = rewards.shape[0]
    advantages = torch.zeros_like(values)
    running = torch.zeros_like(last_values)
    next_value = last_values
    for t in reversed(range(steps)):
        delta = rewards[t] + gamma * next_value - values[t]
        running = delta + gamma * lam * running
        advantages[t] = running
        next_value = values[t]
    return advantages, advantages + values
