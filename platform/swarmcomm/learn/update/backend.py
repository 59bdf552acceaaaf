"""What the update asks of the networks, and its definition by autograd.

TRPO and the value fit never look inside a network. They ask an `UpdateBackend` for the
policy's distribution and values on a batch, and for the derivatives at the current parameters
(`PolicyLinearization`: the surrogate's gradient and Fisher-vector products; the value fit's
gradient). `AutogradBackend` defines every one of them by autograd through the modules' own
forward: it is correct for any `nn.Module` policy with a ``trajectory_distribution`` and any
`StandardizedValue`. `swarmcomm.learn.accelerate` computes the same quantities faster for the
networks it supports, and is chosen only for those (``update_backend``).
"""

from collections.abc import Callable
from typing import Protocol

import torch
from torch import nn

from swarmcomm.learn.models.history import IncrementalActor, PairwiseWindowNet
from swarmcomm.learn.models.policy import log_prob
from swarmcomm.learn.models.value import StandardizedValue

Normal = torch.distributions.Normal
FisherProduct = Callable[[torch.Tensor], torch.Tensor]


class Actor(Protocol):
    """A policy's action means step by step through one batch of episodes (one per batch)."""

    def mean_action(self, windows: torch.Tensor) -> torch.Tensor: ...


class PolicyLinearization(Protocol):
    """The policy at its current parameters on fixed trajectories ``[T, B, D]``.

    Attributes:
        old: the action distribution there ``[T, B, 2]``, detached (TRPO's pi_old).
    """

    old: Normal

    def surrogate_gradient(self, actions: torch.Tensor, advantages: torch.Tensor) -> torch.Tensor:
        """The gradient of ``mean(exp(log pi - log pi_old) A)`` at pi_old, flat in the order of
        ``policy.parameters()``; ``actions`` ``[T, B, 2]``, ``advantages`` ``[T, B]``."""
        ...

    def fisher_product(self, damping: float) -> FisherProduct:
        """``v -> (F + damping I) v``, F the Hessian of the mean KL from pi_old at pi_old."""
        ...


class UpdateBackend(Protocol):
    """How the update evaluates and differentiates the networks (see the module's text)."""

    name: str  # "autograd" or "fast": recorded with every run

    def actor(self, policy: nn.Module) -> Actor:
        """The collection's step-by-step action means."""
        ...

    def mean_action(self, policy: nn.Module, windows: torch.Tensor) -> torch.Tensor:
        """Action means ``[..., 2]`` for windows ``[..., H, D]`` (no autograd)."""
        ...

    def distribution(self, policy: nn.Module, pairs: torch.Tensor) -> Normal:
        """The action distribution over trajectories ``[T, B, D]`` (no autograd)."""
        ...

    def linearize(self, policy: nn.Module, pairs: torch.Tensor) -> PolicyLinearization: ...

    def values(self, value: StandardizedValue, inputs: torch.Tensor) -> torch.Tensor:
        """V over trajectories ``[T, B, ...] -> [T, B]`` (no autograd)."""
        ...

    def value_of(self, value: StandardizedValue, inputs: torch.Tensor) -> torch.Tensor:
        """V of single inputs ``[..., ...] -> [...]`` (the bootstrap values; no autograd)."""
        ...

    def value_gradients(
        self, value: StandardizedValue, inputs: torch.Tensor, targets: torch.Tensor
    ) -> torch.Tensor:
        """Set every parameter's ``.grad`` to the gradient of the mean squared error of the
        standardized prediction against ``targets`` ``[T, B]``; returns that error."""
        ...


class AutogradBackend:
    """The update by autograd through the modules' own forward: the definition."""

    name = "autograd"

    def actor(self, policy: nn.Module) -> Actor:
        net = getattr(policy, "net", None)
        if isinstance(net, PairwiseWindowNet):  # older pairs' encodings kept, step to step
            return IncrementalActor(net)
        return _WindowActor(policy)

    @torch.no_grad()
    def mean_action(self, policy: nn.Module, windows: torch.Tensor) -> torch.Tensor:
        return policy.mean_action(windows)

    @torch.no_grad()
    def distribution(self, policy: nn.Module, pairs: torch.Tensor) -> Normal:
        return policy.trajectory_distribution(pairs)

    def linearize(self, policy: nn.Module, pairs: torch.Tensor) -> PolicyLinearization:
        return AutogradLinearization(policy, pairs)

    @torch.no_grad()
    def values(self, value: StandardizedValue, inputs: torch.Tensor) -> torch.Tensor:
        return value.trajectories(inputs)

    @torch.no_grad()
    def value_of(self, value: StandardizedValue, inputs: torch.Tensor) -> torch.Tensor:
        return value(inputs)

    def value_gradients(
        self, value: StandardizedValue, inputs: torch.Tensor, targets: torch.Tensor
    ) -> torch.Tensor:
        return value.regression_gradients(inputs, targets)


AUTOGRAD = AutogradBackend()


class _WindowActor:
    """A policy's means on every step's whole windows."""

    def __init__(self, policy: nn.Module) -> None:
        self.policy = policy

    @torch.no_grad()
    def mean_action(self, windows: torch.Tensor) -> torch.Tensor:
        return self.policy.mean_action(windows)


class AutogradLinearization:
    """`PolicyLinearization` by autograd: the surrogate's gradient by backpropagation, the
    Fisher-vector product from the policy's Jacobian (`fisher_product`), for any network
    whose ``trajectory_distribution`` returns a `Normal`."""

    def __init__(self, policy: nn.Module, pairs: torch.Tensor) -> None:
        self.params = [p for p in policy.parameters() if p.requires_grad]
        with torch.enable_grad():
            self.dist = policy.trajectory_distribution(pairs)
        self.old = Normal(self.dist.loc.detach(), self.dist.scale.detach(), validate_args=False)

    def surrogate_gradient(self, actions: torch.Tensor, advantages: torch.Tensor) -> torch.Tensor:
        with torch.enable_grad():
            ratio = torch.exp(log_prob(self.dist, actions) - log_prob(self.old, actions))
            surrogate = (ratio * advantages).mean()
            grads = torch.autograd.grad(
                surrogate, self.params, retain_graph=True, allow_unused=True
            )
        return _flat(grads, self.params)

    def fisher_product(self, damping: float) -> FisherProduct:
        """``v -> (J^T H J + damping I) v``: ``J`` the Jacobian of the distribution's
        parameters (its means and scales) in the policy's, ``H`` the Hessian of the mean KL
        from pi_old in those distribution parameters.

        At pi_old this is the KL's Hessian in the policy's parameters (what a double backward
        of the KL computes): the KL's gradient in the distribution parameters vanishes there,
        so the term with the network's second derivatives drops out. ``J v`` comes from
        differentiating the vector-Jacobian product ``J^T w`` in ``w`` (built once), then
        ``J^T`` from one backward: about half the products of a double backward through the
        network, and the same values up to rounding.
        """
        outputs = (self.dist.loc, self.dist.scale)
        with torch.enable_grad():
            probes = [torch.zeros_like(o, requires_grad=True) for o in outputs]
            pullback = torch.autograd.grad(
                outputs, self.params, grad_outputs=probes, create_graph=True, allow_unused=True
            )
            pullback = _flat(pullback, self.params)  # J^T w, linear in the probes w
            leaves = [o.detach().requires_grad_() for o in outputs]
            kl = torch.distributions.kl_divergence(self.old, Normal(*leaves, validate_args=False))
            kl_gradient = torch.autograd.grad(kl.sum(-1).mean(), leaves, create_graph=True)

        def product(vector: torch.Tensor) -> torch.Tensor:
            with torch.enable_grad():
                jacobian_vector = torch.autograd.grad(
                    pullback @ vector, probes, retain_graph=True, allow_unused=True
                )
                jacobian_vector = [
                    torch.zeros_like(w) if j is None else j
                    for j, w in zip(jacobian_vector, probes, strict=True)
                ]
                curvature = torch.autograd.grad(
                    kl_gradient, leaves, grad_outputs=jacobian_vector, retain_graph=True
                )
                pulled = torch.autograd.grad(
                    outputs,
                    self.params,
                    grad_outputs=curvature,
                    retain_graph=True,
                    allow_unused=True,
                )
            return _flat(pulled, self.params) + damping * vector

        return product


def _flat(grads: tuple[torch.Tensor | None, ...], params: list[torch.Tensor]) -> torch.Tensor:
    """Gradients as one flat vector; a parameter that does not enter counts as zeros."""
    return torch.cat(
        [
            (torch.zeros_like(p) if g is None else g).reshape(-1)
            for g, p in zip(grads, params, strict=True)
        ]
    )
