"""Value networks: a robot's history (the paper's) or an arena's global state (a departure)."""

import torch
from torch import nn

from swarmcomm.learn.models.policy import trajectory_outputs
from swarmcomm.learn.models.registry import (
    DEFAULT_NETWORK,
    NetworkShape,
    build_network,
)
from swarmcomm.protocols.registry import SetLayout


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

    def normalized(self, inputs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def normalized_trajectories(self, inputs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self.denormalize(self.normalized(inputs))

    def trajectories(self, inputs: torch.Tensor) -> torch.Tensor:
        """V for whole trajectories ``[T, B, ...] -> [T, B]``."""
        return self.denormalize(self.normalized_trajectories(inputs))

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

    def denormalize(self, output: torch.Tensor) -> torch.Tensor:
        return output * self.target_std + self.target_mean


class ValueNet(StandardizedValue):
    """State-value estimate ``V(h)`` of a robot's history, ``[..., H, D] -> [...]``, by the
    registered network ``network`` with one output (its own parameters, not the policy's)."""

    def __init__(
        self,
        history: int,
        pair_dim: int,
        pair_hidden: int = 128,
        pair_embedding: int = 16,
        head_hidden: int = 64,
        network: str = DEFAULT_NETWORK,
        network_options: dict | None = None,
        neighbours: SetLayout | None = None,
    ) -> None:
        super().__init__()
        sizes = (pair_hidden, pair_embedding, head_hidden)
        shape = NetworkShape(history, pair_dim, 1, *sizes, neighbours)
        self.history = history
        self.net = build_network(network, shape, network_options)

    def normalized(self, histories: torch.Tensor) -> torch.Tensor:
        return self.net(histories).squeeze(-1)

    def normalized_trajectories(self, pairs: torch.Tensor) -> torch.Tensor:
        """The standardized prediction the network is trained on, ``[T, B, D] -> [T, B]``."""
        return trajectory_outputs(self.net, pairs, self.history).squeeze(-1)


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
