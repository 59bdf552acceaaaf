"""The shared policy: a Gaussian over the two wheel commands, its means a network's outputs."""

import torch
from torch import nn

from swarmcomm.learn.models.registry import (
    DEFAULT_NETWORK,
    NetworkShape,
    build_network,
)
from swarmcomm.protocols.registry import SetLayout


class HistoryPolicy(nn.Module):
    """Gaussian policy over the wheel commands with a state-independent log-std.

    ``net`` is the registered network ``network`` (`swarmcomm.learn.models`), built for
    ``history`` pairs of ``pair_dim`` values and ``act_dim`` outputs, the action means (and,
    for a neighbour-set protocol, where its rows lie in a pair: ``neighbours``). One parameter
    set serves every robot.
    """

    def __init__(
        self,
        history: int,
        pair_dim: int,
        act_dim: int = 2,
        pair_hidden: int = 128,
        pair_embedding: int = 16,
        head_hidden: int = 64,
        init_log_std: float = -0.5,
        network: str = DEFAULT_NETWORK,
        network_options: dict | None = None,
        neighbours: SetLayout | None = None,
    ) -> None:
        super().__init__()
        sizes = (pair_hidden, pair_embedding, head_hidden)
        shape = NetworkShape(history, pair_dim, act_dim, *sizes, neighbours)
        self.history = history
        self.net = build_network(network, shape, network_options)
        with torch.no_grad():  # small initial means, as is usual for policy-gradient methods
            output = output_layer(self.net)
            output.weight.mul_(0.01)
            output.bias.zero_()
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))

    def forward(self, histories: torch.Tensor) -> torch.distributions.Normal:
        """Action distribution for ``[..., H, D]`` histories (batch shape ``[...]``, event 2)."""
        mean = self.net(histories)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))

    def mean_action(self, histories: torch.Tensor) -> torch.Tensor:
        return self.net(histories)

    def trajectory_distribution(self, pairs: torch.Tensor) -> torch.distributions.Normal:
        """`forward` for whole trajectories ``[T, B, D]`` (`trajectory_outputs`).

        Unvalidated: the update builds it on every line-search step, and checking the
        parameters (and every ``log_prob``'s sample) would make the host wait for the device
        each time. A non-finite mean surfaces as a non-finite loss, which the line search
        rejects, or as non-finite parameters, which the trainer reports.
        """
        return self.distribution_of(trajectory_outputs(self.net, pairs, self.history))

    def distribution_of(self, mean: torch.Tensor) -> torch.distributions.Normal:
        """The action distribution for the network's outputs ``mean`` ``[..., 2]``."""
        # In memory, not a broadcast view: the update takes logs and quotients of the scale
        # element by element, and a log over a stride-0 view ran ten times slower than over
        # memory (the same floats either way, and the same gradients).
        scale = self.log_std.exp().expand_as(mean).contiguous()
        return torch.distributions.Normal(mean, scale, validate_args=False)


def output_layer(net: nn.Module) -> nn.Linear:
    """The network's last `nn.Linear` (its output layer, in the order of ``net.modules()``)."""
    linears = [module for module in net.modules() if isinstance(module, nn.Linear)]
    if not linears:
        raise ValueError(f"{type(net).__name__} has no nn.Linear output layer to initialize")
    return linears[-1]


def trajectory_outputs(net: nn.Module, pairs: torch.Tensor, history: int) -> torch.Tensor:
    """A network's outputs for every step of whole trajectories ``[T, B, D] -> [T, B, out]``:
    its own ``forward_trajectories`` where it has one, else its forward on every step's
    zero-padded window of ``history`` pairs."""
    if hasattr(net, "forward_trajectories"):
        return net.forward_trajectories(pairs)
    return net(windows_of(pairs, history))


def windows_of(pairs: torch.Tensor, history: int) -> torch.Tensor:
    """Every step's window ``[T, B, H, D]`` of the newest pairs ``[T, B, D]``, oldest first,
    zero-padded before the episode began."""
    padded = torch.cat([pairs.new_zeros(history - 1, *pairs.shape[1:]), pairs])
    steps = pairs.shape[0]
    return torch.stack([padded[k : k + steps] for k in range(history)], dim=2)


def log_prob(dist: torch.distributions.Normal, actions: torch.Tensor) -> torch.Tensor:
    """Joint log-density of the wheel actions, summed over the action dimension."""
    return dist.log_prob(actions).sum(-1)
