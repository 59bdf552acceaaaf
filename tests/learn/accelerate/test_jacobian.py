"""The written-out Jacobian and the closed forms built on it (`FastBackend`) against autograd,
in float64 on small networks, where the two must agree to float64's rounding."""

import pytest
import torch

from helpers import small_policy, windows_from_pairs
from swarmcomm.learn import HistoryPolicy, ValueNet
from swarmcomm.learn.accelerate.backend import FAST
from swarmcomm.learn.accelerate.jacobian import _LinearizedStages
from swarmcomm.learn.accelerate.stages import history_stages
from swarmcomm.learn.models.policy import log_prob
from swarmcomm.learn.models.value import StandardizedValue
from swarmcomm.learn.update.trpo import fisher_vector_product, gaussian_kl

IN_PIECES = pytest.mark.parametrize("rows", [4096, 7], ids=["one-piece", "pieces-of-7"])
"""The written-out Jacobian's passes in one piece of rows, or in many with an uneven last."""
JACOBIAN_ROWS = "swarmcomm.learn.accelerate.jacobian.JACOBIAN_ROWS"


@IN_PIECES
@pytest.mark.parametrize("history", [1, 2, 4])
@pytest.mark.parametrize("standardized", [False, True], ids=["raw", "obs-norm"])
def test_fisher_vector_product_equals_hessian_of_kl(history, standardized, rows, monkeypatch):
    """The products by the written-out Jacobian equal the Hessian of the mean KL (autograd,
    twice), for windows that reach back before the episode (the padding) and standardized
    inputs."""
    monkeypatch.setattr(JACOBIAN_ROWS, rows)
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
    for backend in (FAST, None):  # None: the default, autograd
        kwargs = {} if backend is None else {"backend": backend}
        torch.testing.assert_close(
            fisher_vector_product(policy, pairs, v, 0.0, **kwargs), hessian @ v
        )
        torch.testing.assert_close(
            fisher_vector_product(policy, pairs, v, 0.1, **kwargs), hessian @ v + 0.1 * v
        )


@IN_PIECES
@pytest.mark.parametrize("history", [1, 2, 4])
def test_the_surrogate_gradient_is_autograds(history, rows, monkeypatch):
    """TRPO's gradient in closed form through the Jacobian equals autograd's gradient of the
    surrogate ``mean(exp(log pi - log pi_old) A)`` at the old policy, log-std included."""
    monkeypatch.setattr(JACOBIAN_ROWS, rows)
    policy = small_policy(history)
    with torch.no_grad():
        policy.log_std.copy_(torch.tensor([-0.4, 0.3]))
    g = torch.Generator().manual_seed(1)
    pairs = torch.randn(6, 5, 3, generator=g, dtype=torch.float64)
    actions = torch.randn(6, 5, 2, generator=g, dtype=torch.float64)
    advantages = torch.randn(6, 5, generator=g, dtype=torch.float64)
    log_p = log_prob(policy.trajectory_distribution(pairs), actions)
    surrogate = (torch.exp(log_p - log_p.detach()) * advantages).mean()
    expected = torch.cat(
        [g.reshape(-1) for g in torch.autograd.grad(surrogate, [*policy.parameters()])]
    )
    linearization = FAST.linearize(policy, pairs)
    torch.testing.assert_close(linearization.surrogate_gradient(actions, advantages), expected)


@IN_PIECES
@pytest.mark.parametrize("history", [1, 2, 4])
def test_the_value_fits_gradient_is_autograds(history, rows, monkeypatch):
    """The value fit's gradient of the squared error through the Jacobian equals autograd's
    (`StandardizedValue.regression_gradients`), with standardized inputs, and so does the error."""
    monkeypatch.setattr(JACOBIAN_ROWS, rows)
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
    loss = FAST.value_gradients(value, pairs, targets)
    torch.testing.assert_close(loss, expected_loss)
    for param, grad in zip(value.parameters(), expected, strict=True):
        torch.testing.assert_close(param.grad, grad)


def test_a_linearized_pass_leaves_its_inputs_as_they_were():
    """The passes take the tanh's slope in place over arrays of their own, never over the
    tangent or cotangent they are given."""
    torch.manual_seed(0)
    net = HistoryPolicy(history=2, pair_dim=43).net
    with torch.no_grad():
        _, encoder = _LinearizedStages.of(history_stages(net)[0], torch.randn(300, 43))
    cotangent, tangent = torch.randn(300, 16), torch.randn(300, 43)
    given = cotangent.clone(), tangent.clone()
    encoder.pull(cotangent)
    encoder.push([torch.randn_like(p) for p in net.pair_encoder.parameters()], tangent)
    assert torch.equal(cotangent, given[0]) and torch.equal(tangent, given[1])
