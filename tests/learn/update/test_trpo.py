import pytest
import torch

from helpers import small_policy, windows_from_pairs
from swarmcomm.learn import HistoryNet, HistoryPolicy, conjugate_gradient
from swarmcomm.learn.accelerate.backend import FAST
from swarmcomm.learn.update.backend import AUTOGRAD
from swarmcomm.learn.update.trpo import Batch, gaussian_kl, trpo_step

BACKENDS = pytest.mark.parametrize("backend", [AUTOGRAD, FAST], ids=["autograd", "fast"])


def test_conjugate_gradient_solves_spd_system():
    g = torch.Generator().manual_seed(0)
    m = torch.randn(12, 12, generator=g, dtype=torch.float64)
    a = m @ m.T + 12 * torch.eye(12, dtype=torch.float64)
    b = torch.randn(12, generator=g, dtype=torch.float64)
    x = conjugate_gradient(lambda v: a @ v, b, iterations=50, residual_tol=1e-24)
    torch.testing.assert_close(a @ x, b)


def test_trajectory_forward_equals_window_forward():
    for history in (1, 2, 4):
        net = HistoryNet(history, 5, 3).double()
        pairs = torch.randn(7, 4, 5, dtype=torch.float64)
        torch.testing.assert_close(
            net.forward_trajectories(pairs), net(windows_from_pairs(pairs, history))
        )


def random_batch(policy: HistoryPolicy, steps: int = 50, robots: int = 40) -> Batch:
    g = torch.Generator().manual_seed(1)
    pairs = torch.randn(steps, robots, policy.net.pair_dim, generator=g, dtype=torch.float64)
    with torch.no_grad():
        actions = policy.trajectory_distribution(pairs).sample()
    # Advantages that reward larger first wheel commands: there is a direction to move in.
    advantages = actions[..., 0] - actions[..., 0].mean()
    return Batch(pairs, actions, advantages, torch.zeros(steps, robots, dtype=torch.float64))


@BACKENDS
def test_trpo_step_respects_the_kl_bound_and_improves_the_surrogate(backend):
    for max_kl in (0.001, 0.01, 0.05):
        policy = small_policy(pair_dim=6)
        batch = random_batch(policy)
        with torch.no_grad():
            old = policy.trajectory_distribution(batch.pairs)
        stats = trpo_step(
            policy, batch, max_kl=max_kl, cg_iters=10, cg_damping=0.1, backend=backend
        )
        assert stats.step_accepted
        assert stats.surrogate_gain > 0
        with torch.no_grad():
            measured = float(gaussian_kl(old, policy.trajectory_distribution(batch.pairs)))
        assert measured <= max_kl * (1 + 1e-9)  # the line search accepts KL <= max_kl only
        assert abs(measured - stats.kl) < 1e-9


@BACKENDS
def test_rejected_step_restores_the_parameters(backend):
    policy = small_policy(pair_dim=6)
    batch = random_batch(policy)
    batch.advantages = torch.zeros_like(batch.advantages)  # nothing can improve the surrogate
    before = [p.detach().clone() for p in policy.parameters()]
    stats = trpo_step(policy, batch, max_kl=0.01, backend=backend)
    assert not stats.step_accepted
    for old, new in zip(before, policy.parameters(), strict=True):
        assert torch.equal(old, new)


@BACKENDS
def test_a_step_beyond_the_trust_region_is_rejected_and_the_parameters_restored(backend):
    """The line search measures the KL itself: a full step that the quadratic model
    underestimates (the Fisher taken on 1 of 40 trajectories, no backtracking) is refused."""
    rejected = 0
    for seed in range(10):
        policy = small_policy(pair_dim=6)
        batch = random_batch(policy)
        before = [p.detach().clone() for p in policy.parameters()]
        with torch.no_grad():
            old = policy.trajectory_distribution(batch.pairs)
        generator = torch.Generator().manual_seed(seed)
        stats = trpo_step(
            policy,
            batch,
            max_kl=0.05,
            fvp_subsample=1 / 40,
            line_search_steps=1,
            generator=generator,
            backend=backend,
        )
        with torch.no_grad():
            measured = float(gaussian_kl(old, policy.trajectory_distribution(batch.pairs)))
        if stats.step_accepted:
            assert measured <= 0.05 * (1 + 1e-9)
        else:
            rejected += 1
            assert all(torch.equal(a, b) for a, b in zip(before, policy.parameters(), strict=True))
    assert rejected > 0  # the case under test happened
