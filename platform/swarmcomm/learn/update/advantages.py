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
    next_values = torch.cat([values[1:], last_values.unsqueeze(0)])
    deltas = rewards + gamma * next_values - values  # every step's TD error at once
    # The recursion A_t = delta_t + gamma lam A_{t+1} stays a loop (exact, the same floats on
    # every device), of two element-wise ops per step: on a GPU, two kernel launches.
    advantages = torch.empty_like(values)
    running = torch.zeros_like(last_values)
    for t in reversed(range(rewards.shape[0])):
        running = torch.add(deltas[t], gamma * lam * running, out=advantages[t])
    return advantages, advantages + values
