from unittest.mock import patch

import pytest
import torch

from helpers import windows_from_pairs
from swarmcomm.learn import HistoryNet, HistoryPolicy, conjugate_gradient, fisher_vector_product
from swarmcomm.learn.policy import StandardizedValue, ValueNet, log_prob
from swarmcomm.learn.trpo import Batch, gaussian_kl, surrogate_gradient, trpo_step

IN_PIECES = pytest.mark.parametrize("rows", [4096, 7], ids=["one-piece", "pieces-of-7"])
"""The written-out Jacobian's passes in one piece of rows, or in many with an uneven last."""


def test_conjugate_gradient_solves_spd_system():
    g = torch.Generator().manual_seed(0)
    m = torch.randn(12, 12, generator=g, dtype=torch.float64)
    a = m @ m.T + 12 * torch.eye(12, dtype=torch.float64)
    b = torch.randn(12, generator=g, dtype=torch.float64)
    x = conjugate_gradient(lambda v: a @ v, b, iterations=50, residual_tol=1e-24)
    torch.testing.assert_close(a @ x, b)


def small_policy(history: int = 2, pair_dim: int = 3) -> HistoryPolicy:
    torch.manual_seed(0)
    policy = HistoryPolicy(history, pair_dim, pair_hidden=4, pair_embedding=3, head_hidden=4)
    with torch.no_grad():  # a mean function far from the near-zero initialization
        for p in policy.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return policy.double()


def test_trajectory_forward_equals_window_forward():
    for history in (1, 2, 4):
        net = HistoryNet(history, 5, 3).double()
        pairs = torch.randn(7, 4, 5, dtype=torch.float64)
        torch.testing.assert_close(
            net.forward_trajectories(pairs), net(windows_from_pairs(pairs, history))
        )


@IN_PIECES
@pytest.mark.parametrize("history", [1, 2, 4])
@pytest.mark.parametrize("standardized", [False, True], ids=["raw", "obs-norm"])
def test_fisher_vector_product_equals_hessian_of_kl(history, standardized, rows, monkeypatch):
    """The products by the written-out Jacobian equal the Hessian of the mean KL (autograd,
    twice), for windows that reach back before the episode (the padding) and standardized
    inputs."""
    monkeypatch.setattr("swarmcomm.learn.policy.JACOBIAN_ROWS", rows)
    policy = small_policy(history)
    if standardized:
        policy.net.set_input_statistics(
            torch.rand(3, dtype=torch.float64), torch.rand(3, dtype=torch.float64) + 0.5, clip=1.0
        )
    pairs = torch.randn(5, 4, 3, dtype=torch.float64)
    windows = windows_from_pairs(pairs, history)
    names = [name for name, _ in policy.named_parameters()]
    shapes = [p.shape for p in policy.parameters()]
    flat = torch.cat([p.detach().reshape(-1) for p in policy.parameters()])
    with torch.no_grad():
        old = policy(windows)

    def kl_at(vector: torch.Tensor) -> torch.Tensor:
        values, offset = {}, 0
        for name, shape in zip(names, shapes, strict=True):
            size = shape.numel()
            values[name] = vector[offset : offset + size].reshape(shape)
            offset += size
        return gaussian_kl(old, torch.func.functional_call(policy, values, (windows,)))

    hessian = torch.autograd.functional.hessian(kl_at, flat)
    v = torch.randn(flat.numel(), dtype=torch.float64)
    torch.testing.assert_close(fisher_vector_product(policy, pairs, v, 0.0), hessian @ v)
    torch.testing.assert_close(fisher_vector_product(policy, pairs, v, 0.1), hessian @ v + 0.1 * v)


@IN_PIECES
@pytest.mark.parametrize("history", [1, 2, 4])
def test_the_surrogate_gradient_is_autograds(history, rows):
    """TRPO's gradient in closed form through the Jacobian equals autograd's gradient of the
    surrogate ``mean(exp(log pi - log pi_old) A)`` at the old policy, log-std included."""
    policy = small_policy(history)
    with torch.no_grad():
        policy.log_std.copy_(torch.tensor([-0.4, 0.3]))
    batch = random_batch(policy, steps=6, robots=5)
    batch.advantages = torch.randn(6, 5, generator=torch.Generator().manual_seed(2)).double()
    log_p = log_prob(policy.trajectory_distribution(batch.pairs), batch.actions)
    surrogate = (torch.exp(log_p - log_p.detach()) * batch.advantages).mean()
    expected = torch.cat(
        [g.reshape(-1) for g in torch.autograd.grad(surrogate, [*policy.parameters()])]
    )
    with patch("swarmcomm.learn.policy.JACOBIAN_ROWS", rows), torch.no_grad():
        jacobian = policy.net.trajectory_jacobian(batch.pairs)
        dist = policy.distribution_of(jacobian.outputs)
        torch.testing.assert_close(surrogate_gradient(policy, jacobian, dist, batch), expected)


@IN_PIECES
@pytest.mark.parametrize("history", [1, 2, 4])
def test_the_value_fits_gradient_is_autograds(history, rows):
    """The value fit's gradient of the squared error through the Jacobian equals autograd's
    (`StandardizedValue.regression_gradients`), with standardized inputs, and so does the error."""
    torch.manual_seed(0)
    value = ValueNet(history, 5, pair_hidden=6, pair_embedding=3, head_hidden=4).double()
    with torch.no_grad():
        for p in value.parameters():
            p.add_(0.3 * torch.randn_like(p))
    value.net.set_input_statistics(
        torch.rand(5, dtype=torch.float64), torch.rand(5, dtype=torch.float64) + 0.5, clip=1.0
    )
    pairs = torch.randn(6, 4, 5, dtype=torch.float64)
    targets = torch.randn(6, 4, dtype=torch.float64)
    expected_loss = StandardizedValue.regression_gradients(value, pairs, targets)
    expected = [p.grad.clone() for p in value.parameters()]
    with patch("swarmcomm.learn.policy.JACOBIAN_ROWS", rows):
        loss = value.regression_gradients(pairs, targets)
    torch.testing.assert_close(loss, expected_loss)
    for param, grad in zip(value.parameters(), expected, strict=True):
        torch.testing.assert_close(param.grad, grad)


def random_batch(policy: HistoryPolicy, steps: int = 50, robots: int = 40) -> Batch:
    g = torch.Generator().manual_seed(1)
    pairs = torch.randn(steps, robots, policy.net.pair_dim, generator=g, dtype=torch.float64)
    with torch.no_grad():
        actions = policy.trajectory_distribution(pairs).sample()
    # Advantages that reward larger first wheel commands: there is a direction to move in.
    advantages = actions[..., 0] - actions[..., 0].mean()
    return Batch(pairs, actions, advantages, torch.zeros(steps, robots, dtype=torch.float64))


def test_trpo_step_respects_the_kl_bound_and_improves_the_surrogate():
    for max_kl in (0.001, 0.01, 0.05):
        policy = small_policy(pair_dim=6)
        batch = random_batch(policy)
        with torch.no_grad():
            old = policy.trajectory_distribution(batch.pairs)
        stats = trpo_step(policy, batch, max_kl=max_kl, cg_iters=10, cg_damping=0.1)
        assert stats.step_accepted
        assert stats.surrogate_gain > 0
        with torch.no_grad():
            measured = float(gaussian_kl(old, policy.trajectory_distribution(batch.pairs)))
        assert measured <= max_kl * (1 + 1e-9)  # the line search accepts KL <= max_kl only
        assert abs(measured - stats.kl) < 1e-9


def test_rejected_step_restores_the_parameters():
    policy = small_policy(pair_dim=6)
    batch = random_batch(policy)
    batch.advantages = torch.zeros_like(batch.advantages)  # nothing can improve the surrogate
    before = [p.detach().clone() for p in policy.parameters()]
    stats = trpo_step(policy, batch, max_kl=0.01)
    assert not stats.step_accepted
    for old, new in zip(before, policy.parameters(), strict=True):
        assert torch.equal(old, new)


def test_a_step_beyond_the_trust_region_is_rejected_and_the_parameters_restored():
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
        )
        with torch.no_grad():
            measured = float(gaussian_kl(old, policy.trajectory_distribution(batch.pairs)))
        if stats.step_accepted:
            assert measured <= 0.05 * (1 + 1e-9)
        else:
            rejected += 1
            assert all(torch.equal(a, b) for a, b in zip(before, policy.parameters(), strict=True))
    assert rejected > 0  # the case under test happened
