import pytest
import torch

from helpers import small_policy, windows_from_pairs
from swarmcomm.learn import HistoryNet, HistoryPolicy, conjugate_gradient
from swarmcomm.learn.accelerate.backend import FAST
from swarmcomm.learn.update.backend import AUTOGRAD
from swarmcomm.learn.update.trpo import Batch, gaussian_kl, trpo_step
from swarmcomm.protocols.registry import SetLayout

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


SET_LAYOUT = SetLayout(own=3, rows=4, row_dim=5)


def policy_of(network: str) -> HistoryPolicy:
    """A float64 policy of a few units of ``network``, its parameters far from the near-zero
    start, seeded; a set network reads `SET_LAYOUT`, the others pairs of 6 values."""
    set_network = network.startswith(("me-", "concat"))
    torch.manual_seed(0)
    policy = HistoryPolicy(
        2, SET_LAYOUT.size if set_network else 6, pair_hidden=4, pair_embedding=3,
        head_hidden=4, network=network,
        network_options={"me-nn": {"hidden": 4}, "concat-k": {"k": 2}}.get(network),
        neighbours=SET_LAYOUT if set_network else None,
    )  # fmt: skip
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return policy.double()


def random_pairs(pair_dim: int, steps: int = 30, robots: int = 20) -> torch.Tensor:
    """``[T, B, D]`` normal pairs; for a set layout the mask is 0 or 1, some sets empty."""
    g = torch.Generator().manual_seed(3)
    pairs = torch.randn(steps, robots, pair_dim, generator=g, dtype=torch.float64)
    if pair_dim == SET_LAYOUT.size:
        mask = torch.rand(steps, robots, SET_LAYOUT.rows, generator=g) < 0.4
        pairs[..., -SET_LAYOUT.rows :] = mask.double()
    return pairs


def kl_hessian_product(policy: HistoryPolicy, pairs: torch.Tensor, vector: torch.Tensor):
    """The Hessian of the mean KL from the current policy, in its parameters, times
    ``vector``: by double backward, the Fisher-vector product's definition."""
    params = list(policy.parameters())
    with torch.no_grad():
        old = policy.trajectory_distribution(pairs)
    kl = gaussian_kl(old, policy.trajectory_distribution(pairs))
    gradient = torch.autograd.grad(kl, params, create_graph=True)
    gradient = torch.cat([g.reshape(-1) for g in gradient])
    hessian_vector = torch.autograd.grad(gradient @ vector, params)
    return torch.cat([h.reshape(-1) for h in hessian_vector])


@pytest.mark.parametrize(
    "network, backend",
    [
        ("history", AUTOGRAD),
        ("history", FAST),
        ("history-relu", AUTOGRAD),
        ("me-nn", AUTOGRAD),
        ("me-rbf", AUTOGRAD),
        ("concat-k", AUTOGRAD),
    ],
)
def test_the_fisher_product_is_the_hessian_of_the_mean_kl(network, backend):
    policy = policy_of(network)
    pairs = random_pairs(policy.net.pair_dim)
    n_params = sum(p.numel() for p in policy.parameters())
    vector = torch.randn(n_params, generator=torch.Generator().manual_seed(4), dtype=torch.float64)
    expected = kl_hessian_product(policy, pairs, vector)
    product = backend.linearize(policy, pairs).fisher_product(0.1)
    torch.testing.assert_close(product(vector), expected + 0.1 * vector, rtol=1e-9, atol=1e-12)
    assert float(vector @ product(vector)) > 0  # positive definite, as conjugate gradient needs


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
