"""The accelerated update: `UpdateBackend` for the networks `supports` accepts.

The same quantities as `AutogradBackend` (to float rounding), by other means: forward passes
through the compiled tanh and the sparse first layer (`forward`), and the derivatives in
closed form for the Gaussian policy, pulled back through the written-out Jacobian
(`TrajectoryJacobian`) instead of autograd's graph. Every method checks the module it is given
and raises `Unsupported` for one it does not implement, so nothing is ever computed for a
network other than the one it is. A centralized critic (not a history network) is fitted by
autograd under this backend too.
"""

import torch
from torch import nn

from swarmcomm.learn.accelerate import forward
from swarmcomm.learn.accelerate.jacobian import TrajectoryJacobian
from swarmcomm.learn.accelerate.stages import Unsupported, model_problems
from swarmcomm.learn.models.policy import HistoryPolicy
from swarmcomm.learn.models.value import StandardizedValue, ValueNet
from swarmcomm.learn.update.backend import Actor, AutogradBackend, FisherProduct, Normal


def require_model(module: nn.Module) -> None:
    """`Unsupported` unless ``module`` is a `HistoryPolicy` or a `ValueNet` itself; its network
    is checked wherever its layers are read (`history_stages`), once per pass."""
    problems = model_problems(module)
    if problems:
        raise Unsupported("; ".join(problems))


class FastBackend(AutogradBackend):
    """The update by the accelerators (see the module's text)."""

    name = "fast"

    def actor(self, policy: HistoryPolicy) -> Actor:
        require_model(policy)
        return forward.episode_actor(policy.net)

    def mean_action(self, policy: HistoryPolicy, windows: torch.Tensor) -> torch.Tensor:
        require_model(policy)
        return forward.forward(policy.net, windows)

    def distribution(self, policy: HistoryPolicy, pairs: torch.Tensor) -> Normal:
        require_model(policy)
        with torch.no_grad():
            return policy.distribution_of(forward.forward_trajectories(policy.net, pairs))

    def linearize(self, policy: HistoryPolicy, pairs: torch.Tensor) -> "JacobianLinearization":
        require_model(policy)
        if not all(p.requires_grad for p in policy.parameters()):
            raise Unsupported("a frozen parameter: the written-out update trains them all")
        return JacobianLinearization(policy, pairs)

    def values(self, value: StandardizedValue, inputs: torch.Tensor) -> torch.Tensor:
        if not isinstance(value, ValueNet):
            return super().values(value, inputs)
        require_model(value)
        outputs = forward.forward_trajectories(value.net, inputs).squeeze(-1)
        return value.denormalize(outputs)

    def value_of(self, value: StandardizedValue, inputs: torch.Tensor) -> torch.Tensor:
        if not isinstance(value, ValueNet):
            return super().value_of(value, inputs)
        require_model(value)
        with torch.no_grad():
            return value.denormalize(forward.forward(value.net, inputs).squeeze(-1))

    def value_gradients(
        self, value: StandardizedValue, inputs: torch.Tensor, targets: torch.Tensor
    ) -> torch.Tensor:
        """The squared error's gradient as ``J^T`` of its gradient in the outputs."""
        if not isinstance(value, ValueNet):
            return super().value_gradients(value, inputs, targets)
        require_model(value)
        jacobian = TrajectoryJacobian(value.net, inputs)
        residual = jacobian.outputs.squeeze(-1) - targets  # [T, B]
        grads = jacobian.vjp(residual.mul(2 / residual.numel()).unsqueeze(-1))
        for param, grad in zip(value.net.parameters(), grads, strict=True):
            param.grad = grad
        return (residual * residual).mean()


FAST = FastBackend()


class JacobianLinearization:
    """`PolicyLinearization` of a `HistoryPolicy` by its network's written-out Jacobian, with
    the Gaussian's derivatives in closed form."""

    def __init__(self, policy: HistoryPolicy, pairs: torch.Tensor) -> None:
        self.policy, self.pairs = policy, pairs
        with torch.no_grad():
            self.jacobian = TrajectoryJacobian(policy.net, pairs)
            self.old = policy.distribution_of(self.jacobian.outputs)

    @torch.no_grad()
    def surrogate_gradient(self, actions: torch.Tensor, advantages: torch.Tensor) -> torch.Tensor:
        """At the old policy the ratios are 1, so the gradient is that of ``mean(A log pi)``.
        For the Gaussian with means ``mu`` (the network's outputs) and log-std ``s``, with
        ``z = (a - mu) / sigma``: ``d/d mu = A z / (sigma N)``, pulled back through the network
        by ``J^T``, and ``d/d s = sum A (z^2 - 1) / N``."""
        dist, policy = self.old, self.policy
        weight = (advantages / advantages.numel()).unsqueeze(-1)  # [T, B, 1]
        z = (actions - dist.loc) / dist.scale
        net_grads = self.jacobian.vjp(weight * z / dist.scale)
        log_std_grad = (weight * (z * z - 1)).sum((0, 1))
        names = [f"net.{name}" for name, _ in policy.net.named_parameters()]
        grads = {**dict(zip(names, net_grads, strict=True)), "log_std": log_std_grad}
        return torch.cat([grads[name].reshape(-1) for name, _ in policy.named_parameters()])

    def fisher_product(self, damping: float) -> FisherProduct:
        """For a Gaussian with state-independent log-std the Fisher is known in closed form:
        ``J^T diag(1 / sigma^2) J / n`` for the mean network (J the Jacobian of the action
        means over all ``n`` samples) and ``2 I`` for the log-std, with no cross terms; each
        product is ``J v`` forward and ``J^T u`` back, by matrix products alone."""
        policy, jacobian = self.policy, self.jacobian
        names = [name for name, _ in policy.named_parameters()]
        net_index = [i for i, name in enumerate(names) if name != "log_std"]
        sizes = [p.numel() for p in policy.parameters()]
        shapes = [p.shape for p in policy.parameters()]
        inverse_variance = policy.log_std.detach().mul(-2).exp()
        n_samples = self.pairs.shape[0] * self.pairs.shape[1]

        @torch.no_grad()
        def product(vector: torch.Tensor) -> torch.Tensor:
            chunks = [c.view(shape) for c, shape in zip(vector.split(sizes), shapes, strict=True)]
            jv = jacobian.jvp([chunks[i] for i in net_index])
            jtu = jacobian.vjp(jv * (inverse_variance / n_samples))
            parts = [2.0 * chunk.reshape(-1) for chunk in chunks]  # the log-std block
            for g, i in zip(jtu, net_index, strict=True):
                parts[i] = g.reshape(-1)
            return torch.cat(parts) + damping * vector

        return product
