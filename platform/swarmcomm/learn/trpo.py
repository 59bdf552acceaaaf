"""Trust Region Policy Optimization (Schulman et al. 2015) with parameter sharing.

All robots' transitions form one batch for the single shared policy (paper, Section 3.3). The
step: the surrogate gradient g, the natural direction s = F^-1 g by conjugate gradient on
Fisher-vector products (on a subsample of the batch), scaled so that 0.5 s^T F s = max_kl, then
a backtracking line search that accepts the first step improving the surrogate with a mean KL
within max_kl, and restores the old parameters when none does.

Device-agnostic: everything runs where the batch and the networks are. Random subsets come from
a CPU generator (the same draws on every device). The host waits for the device a fixed number
of times per update, whatever the batch: for the conjugate-gradient residual once per
iteration, for the loss and KL once per line-search step, and for a few reported statistics.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch.nn.utils import parameters_to_vector

from swarmcomm.learn.policy import HistoryPolicy, StandardizedValue, TrajectoryJacobian, log_prob


def conjugate_gradient(
    matvec: Callable[[torch.Tensor], torch.Tensor],
    b: torch.Tensor,
    iterations: int = 10,
    residual_tol: float = 1e-10,
) -> torch.Tensor:
    """Approximately solve ``A x = b`` for symmetric positive-definite ``A`` given ``x -> A x``."""
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    r_dot = r @ r
    for _ in range(iterations):
        if r_dot < residual_tol:
            break
        ap = matvec(p)
        alpha = r_dot / (p @ ap)
        x += alpha * p
        r -= alpha * ap
        new_r_dot = r @ r
        p = r + (new_r_dot / r_dot) * p
        r_dot = new_r_dot
    return x


def gaussian_kl(old: torch.distributions.Normal, new: torch.distributions.Normal) -> torch.Tensor:
    """Mean over samples of KL(old || new), summed over action dimensions."""
    return torch.distributions.kl_divergence(old, new).sum(-1).mean()


def fisher_product(
    policy: HistoryPolicy,
    pairs: torch.Tensor,
    damping: float,
    jacobian: TrajectoryJacobian | None = None,
) -> Callable[[torch.Tensor], torch.Tensor]:
    """``v -> (F + damping I) v``, F the Hessian of the mean KL at the current parameters.

    For a Gaussian with state-independent log-std the Fisher is known in closed form:
    ``J^T diag(1 / sigma^2) J / n`` for the mean network (J the Jacobian of the action means
    over all ``n`` samples) and ``2 I`` for the log-std, with no cross terms. The network is
    linearized once (`HistoryNet.trajectory_jacobian`); each product is then ``J v`` forward
    and ``J^T u`` back, by matrix products alone.

    Args:
        pairs: trajectories ``[T, B, D]`` (see `HistoryNet.forward_trajectories`).
        jacobian: the policy network's at ``pairs``, if already taken.
    """
    names = [name for name, _ in policy.named_parameters()]
    net_index = [i for i, name in enumerate(names) if name != "log_std"]
    sizes = [p.numel() for p in policy.parameters()]
    shapes = [p.shape for p in policy.parameters()]
    if jacobian is None:
        jacobian = policy.net.trajectory_jacobian(pairs)
    inverse_variance = policy.log_std.detach().mul(-2).exp()
    n_samples = pairs.shape[0] * pairs.shape[1]

    def product(vector: torch.Tensor) -> torch.Tensor:
        chunks = [c.view(shape) for c, shape in zip(vector.split(sizes), shapes, strict=True)]
        jv = jacobian.jvp([chunks[i] for i in net_index])
        jtu = jacobian.vjp(jv * (inverse_variance / n_samples))
        parts = [2.0 * chunk.reshape(-1) for chunk in chunks]  # the log-std block
        for g, i in zip(jtu, net_index, strict=True):
            parts[i] = g.reshape(-1)
        return torch.cat(parts) + damping * vector

    return product


def fisher_vector_product(
    policy: HistoryPolicy, pairs: torch.Tensor, vector: torch.Tensor, damping: float
) -> torch.Tensor:
    """``(F + damping I) v`` (see `fisher_product`)."""
    return fisher_product(policy, pairs, damping)(vector)


@dataclass
class TRPOStats:
    kl: float
    entropy: float
    surrogate_gain: float
    line_search_steps: int
    step_accepted: bool


@dataclass
class Batch:
    """Whole trajectories of ``T`` steps for ``B`` robots (all arenas' robots side by side).

    Attributes:
        pairs: ``[T, B, D]`` the newest (previous action, observation) pair of each window.
        actions: ``[T, B, 2]``; advantages, returns: ``[T, B]``.
    """

    pairs: torch.Tensor
    actions: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor

    @property
    def n_trajectories(self) -> int:
        return self.pairs.shape[1]


def trpo_step(
    policy: HistoryPolicy,
    batch: Batch,
    max_kl: float = 0.01,
    cg_iters: int = 10,
    cg_damping: float = 0.1,
    fvp_subsample: float = 1.0,
    line_search_steps: int = 10,
    backtrack: float = 0.5,
    generator: torch.Generator | None = None,
) -> TRPOStats:
    """One TRPO policy update in place; returns what happened."""
    params = [p for p in policy.parameters() if p.requires_grad]
    # One linearization gives the old policy and the surrogate's gradient (`surrogate_gradient`).
    with torch.no_grad():
        jacobian = policy.net.trajectory_jacobian(batch.pairs)
        old_dist = policy.distribution_of(jacobian.outputs)
        old_log_prob = log_prob(old_dist, batch.actions)
        g = surrogate_gradient(policy, jacobian, old_dist, batch)

    def surrogate(log_prob_now: torch.Tensor) -> torch.Tensor:
        return (torch.exp(log_prob_now - old_log_prob) * batch.advantages).mean()

    def surrogate_and_kl() -> tuple[torch.Tensor, torch.Tensor]:
        """The surrogate objective and the mean KL from the old policy, from one forward pass."""
        dist = policy.trajectory_distribution(batch.pairs)
        return surrogate(log_prob(dist, batch.actions)), gaussian_kl(old_dist, dist)

    entropy = float(old_dist.entropy().sum(-1).mean())
    if not torch.isfinite(g).all():
        raise FloatingPointError("non-finite policy gradient")

    n = batch.n_trajectories
    n_sub = max(1, int(round(fvp_subsample * n)))
    sub = batch.pairs
    if n_sub < n:  # a random subset of whole trajectories
        chosen = torch.randperm(n, generator=generator)[:n_sub]
        sub = batch.pairs.index_select(1, chosen.to(batch.pairs.device))

    fvp = fisher_product(policy, sub, cg_damping, jacobian if n_sub == n else None)

    direction = conjugate_gradient(fvp, g, cg_iters)
    shs = 0.5 * direction @ fvp(direction)
    if not (torch.isfinite(shs) and shs > 0):
        return TRPOStats(0.0, entropy, 0.0, 0, False)
    full_step = direction * torch.sqrt(max_kl / shs)

    old_params = parameters_to_vector(params).detach().clone()
    old_loss = float(batch.advantages.mean())  # the surrogate at the old policy: ratios of 1
    with torch.no_grad():
        for k in range(line_search_steps):
            copy_into_parameters(old_params + backtrack**k * full_step, params)
            new_loss, kl = torch.stack(surrogate_and_kl()).tolist()  # one read-back
            if kl <= max_kl and new_loss > old_loss and math.isfinite(new_loss):
                return TRPOStats(kl, entropy, new_loss - old_loss, k + 1, True)
        copy_into_parameters(old_params, params)
    return TRPOStats(0.0, entropy, 0.0, line_search_steps, False)


def surrogate_gradient(
    policy: HistoryPolicy,
    jacobian: TrajectoryJacobian,
    dist: torch.distributions.Normal,
    batch: Batch,
) -> torch.Tensor:
    """The gradient of TRPO's surrogate ``mean(exp(log pi - log pi_old) A)`` at the old
    policy, flat in the order of ``policy.parameters()``, without autograd.

    There the ratios are 1, so the gradient is that of ``mean(A log pi)``. For the Gaussian
    with means ``mu`` (the network's outputs) and log-std ``s``, with ``z = (a - mu) / sigma``:
    ``d/d mu = A z / (sigma N)``, pulled back through the network by ``J^T``
    (`TrajectoryJacobian.vjp`), and ``d/d s = sum A (z^2 - 1) / N``.

    Args:
        jacobian: the policy network's, at ``batch.pairs``; dist: the policy's distribution there
            (`HistoryPolicy.distribution_of` its outputs).
    """
    weight = (batch.advantages / batch.advantages.numel()).unsqueeze(-1)  # [T, B, 1]
    z = (batch.actions - dist.loc) / dist.scale
    net_grads = jacobian.vjp(weight * z / dist.scale)
    log_std_grad = (weight * (z * z - 1)).sum((0, 1))
    names = [f"net.{name}" for name, _ in policy.net.named_parameters()]
    grads = {**dict(zip(names, net_grads, strict=True)), "log_std": log_std_grad}
    return torch.cat([grads[name].reshape(-1) for name, _ in policy.named_parameters()])


def copy_into_parameters(vector: torch.Tensor, params: list[torch.Tensor]) -> None:
    """Write a flat ``vector`` into ``params`` in place, each keeping its own storage.

    ``torch.nn.utils.vector_to_parameters`` makes each parameter a view into the vector, at an
    offset that is not aligned as a fresh tensor is; a matrix product on such a weight rounds
    differently from one on the same values loaded from a checkpoint, so a resumed run would
    drift from the uninterrupted one.
    """
    for param, chunk in zip(params, vector.split([p.numel() for p in params]), strict=True):
        param.copy_(chunk.view_as(param))


def fit_value(
    value: StandardizedValue,
    optimizer: torch.optim.Optimizer,
    inputs: torch.Tensor,
    returns: torch.Tensor,
    epochs: int,
    minibatch: int,
    generator: torch.Generator | None = None,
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
            loss = value.regression_gradients(
                inputs.index_select(1, index), targets.index_select(1, index)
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
