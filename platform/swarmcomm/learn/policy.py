"""The paper's weight-sharing history policy (Section 3.2, Figure 2) and a value network.

Input: a robot's history window ``[..., history, pair_dim]`` of (previous action, observation)
pairs. Every pair goes through the *same* two layers (``pair_dim -> pair_hidden ->
pair_embedding``, tanh); the ``history`` embeddings are concatenated and a third hidden layer
(``history * pair_embedding -> head_hidden``, tanh) feeds a linear output. The policy outputs the
means of the two wheel actions of a Gaussian with a state-independent log-std; the value network
has the same shape with its own parameters and one output. One parameter set serves every robot,
so the parameter count does not depend on the swarm size, and robots are treated alike.
"""

import torch
from torch import nn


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

    def forward(self, histories: torch.Tensor) -> torch.Tensor:
        embedded = self.pair_encoder(histories)  # [..., H, E]
        return self.head(embedded.flatten(start_dim=-2))

    def forward_trajectories(self, pairs: torch.Tensor) -> torch.Tensor:
        """The same outputs for every step of whole trajectories, encoding each pair once.

        A pair enters ``history`` consecutive windows, so encoding the ``T`` pairs of a
        trajectory once (instead of ``T x history`` window entries) divides the cost of the
        shared layers by ``history``.

        Args:
            pairs: ``[T, B, D]``, the newest pair of every step's window, from episode start.
        Returns:
            ``[T, B, out_dim]``, equal to ``forward`` on the zero-padded windows.
        """
        steps = pairs.shape[0]
        embedded = self.pair_encoder(pairs)  # [T, B, E]
        padding = self.pair_encoder(pairs.new_zeros(self.pair_dim)).expand_as(embedded)
        padded = torch.cat([padding[: self.history - 1], embedded])  # [T + H - 1, B, E]
        windows = [padded[k : k + steps] for k in range(self.history)]  # oldest first
        return self.head(torch.cat(windows, dim=-1))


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
        """`forward` for whole trajectories ``[T, B, D]`` (`HistoryNet.forward_trajectories`)."""
        mean = self.net.forward_trajectories(pairs)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))


class ValueNet(nn.Module):
    """State-value estimate ``V(h)`` of a robot's history, ``[..., H, D] -> [...]``.

    Returns are large (hundreds for the edge task), so the network predicts them standardized:
    ``V = net(h) * target_std + target_mean``, the statistics being those of the latest batch of
    returns it was fitted to (buffers, saved with the state dict).
    """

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
        self.register_buffer("target_mean", torch.zeros(()))
        self.register_buffer("target_std", torch.ones(()))

    def forward(self, histories: torch.Tensor) -> torch.Tensor:
        return self._denormalize(self.net(histories).squeeze(-1))

    def trajectories(self, pairs: torch.Tensor) -> torch.Tensor:
        """V for whole trajectories ``[T, B, D] -> [T, B]``."""
        return self._denormalize(self.normalized_trajectories(pairs))

    def normalized_trajectories(self, pairs: torch.Tensor) -> torch.Tensor:
        """The standardized prediction the network is trained on, ``[T, B]``."""
        return self.net.forward_trajectories(pairs).squeeze(-1)

    def set_target_statistics(self, returns: torch.Tensor) -> None:
        self.target_mean.copy_(returns.mean())
        self.target_std.copy_(returns.std().clamp_min(1e-6))

    def _denormalize(self, output: torch.Tensor) -> torch.Tensor:
        return output * self.target_std + self.target_mean


def log_prob(dist: torch.distributions.Normal, actions: torch.Tensor) -> torch.Tensor:
    """Joint log-density of the wheel actions, summed over the action dimension."""
    return dist.log_prob(actions).sum(-1)
