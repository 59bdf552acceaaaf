"""Trust Region Policy Optimization (Schulman et al. 2015) with parameter sharing.

All robots' transitions form one batch for the single shared policy (paper, Section 3.3). The
step: the surrogate gradient g, the natural direction s = F^-1 g by conjugate gradient on
Fisher-vector products (on a subsample of the batch), scaled so that 0.5 s^T F s = max_kl, then
a backtracking line search that accepts the first step improving the surrogate with a mean KL
within max_kl, and restores the old parameters when none does. The derivatives come from an
`UpdateBackend` (autograd by default; the accelerators where they support the network).

Device-agnostic: everything runs where the batch and the networks are. Random subsets come from
a CPU generator (the same draws on every device). The host waits for the device a fixed number
of times per update, whatever the batch: for the conjugate-gradient residual once per
iteration, for the loss and KL once per line-search step, and for a few reported statistics.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn.utils import parameters_to_vector

from swarmcomm.learn.models.policy import log_prob
from swarmcomm.learn.update.backend import AUTOGRAD, UpdateBackend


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


def fisher_vector_product(
    policy: nn.Module,
    pairs: torch.Tensor,
    vector: torch.Tensor,
    damping: float,
    backend: UpdateBackend = AUTOGRAD,
) -> torch.Tensor:
    """``(F + damping I) v`` at the policy's current parameters on trajectories ``pairs``."""
    return backend.linearize(policy, pairs).fisher_product(damping)(vector)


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
    policy: nn.Module,
    batch: Batch,
    max_kl: float = 0.01,
    cg_iters: int = 10,
    cg_damping: float = 0.1,
    fvp_subsample: float = 1.0,
    line_search_steps: int = 10,
    backtrack: float = 0.5,
    generator: torch.Generator | None = None,
    backend: UpdateBackend = AUTOGRAD,
) -> TRPOStats:
    """One TRPO policy update in place; returns what happened."""
    params = [p for p in policy.parameters() if p.requires_grad]
    linearization = backend.linearize(policy, batch.pairs)
    old_dist = linearization.old
    with torch.no_grad():
        old_log_prob = log_prob(old_dist, batch.actions)
    g = linearization.surrogate_gradient(batch.actions, batch.advantages)

    def surrogate(log_prob_now: torch.Tensor) -> torch.Tensor:
        return (torch.exp(log_prob_now - old_log_prob) * batch.advantages).mean()

    def surrogate_and_kl() -> tuple[torch.Tensor, torch.Tensor]:
        """The surrogate objective and the mean KL from the old policy, from one forward pass."""
        dist = backend.distribution(policy, batch.pairs)
        return surrogate(log_prob(dist, batch.actions)), gaussian_kl(old_dist, dist)

    entropy = float(old_dist.entropy().sum(-1).mean())
    if not torch.isfinite(g).all():
        raise FloatingPointError("non-finite policy gradient")

    n = batch.n_trajectories
    n_sub = max(1, int(round(fvp_subsample * n)))
    if n_sub < n:  # a random subset of whole trajectories
        chosen = torch.randperm(n, generator=generator)[:n_sub]
        sub = batch.pairs.index_select(1, chosen.to(batch.pairs.device))
        del linearization  # the whole batch's graph, if any, is not needed any more
        linearization = backend.linearize(policy, sub)
    fvp = linearization.fisher_product(cg_damping)

    with torch.no_grad():
        direction = conjugate_gradient(fvp, g, cg_iters)
        shs = 0.5 * direction @ fvp(direction)
    del fvp, linearization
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


def copy_into_parameters(vector: torch.Tensor, params: list[torch.Tensor]) -> None:
    """Write a flat ``vector`` into ``params`` in place, each keeping its own storage.

    ``torch.nn.utils.vector_to_parameters`` makes each parameter a view into the vector, at an
    offset that is not aligned as a fresh tensor is; a matrix product on such a weight rounds
    differently from one on the same values loaded from a checkpoint, so a resumed run would
    drift from the uninterrupted one.
    """
    for param, chunk in zip(params, vector.split([p.numel() for p in params]), strict=True):
        param.copy_(chunk.view_as(param))
