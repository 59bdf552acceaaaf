"""The networks' sigmoid form computes the tanh networks of the paper, values and gradients;
by default the CPU runs the tanh layers themselves."""

import pytest
import torch
from torch import nn

import swarmcomm.learn.policy as policy_module
from swarmcomm.learn import HistoryPolicy
from swarmcomm.learn.policy import CentralValueNet
from swarmcomm.learn.sigmoid_form import affine, tanh_layer, to_tanh


def plain_tanh_net(net, histories: torch.Tensor) -> torch.Tensor:
    """The history network as its modules say: nn.Linear and nn.Tanh, one after the other."""
    return net.head(net.pair_encoder(histories).flatten(start_dim=-2))


@pytest.fixture
def sigmoid_form(monkeypatch):
    """The networks in sigmoid form on the CPU (an option, off by default)."""
    monkeypatch.setattr(policy_module, "SIGMOID_FORM_ON_CPU", True)


def test_a_tanh_layer_in_sigmoid_form_is_tanh():
    torch.manual_seed(0)
    layer, after = nn.Linear(7, 5), nn.Linear(5, 3)
    x = torch.randn(100, 7, dtype=torch.float64) * 4
    layer.double(), after.double()
    hidden = tanh_layer(x, layer, from_sigmoid=False)
    torch.testing.assert_close(to_tanh(hidden), torch.tanh(layer(x)), rtol=0, atol=1e-15)
    out = affine(hidden, after, from_sigmoid=True)
    torch.testing.assert_close(out, after(torch.tanh(layer(x))), rtol=0, atol=1e-14)


def test_the_history_policy_is_the_papers_tanh_network(sigmoid_form):
    torch.manual_seed(1)
    policy = HistoryPolicy(history=4, pair_dim=43)
    with torch.no_grad():  # a policy that has learnt, not the small initial output layer
        policy.net.head[-1].weight.normal_()
    histories = torch.randn(64, 4, 43) * 3
    reference = plain_tanh_net(policy.net, histories)
    torch.testing.assert_close(policy.mean_action(histories), reference, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(
        policy.net.encode(histories), policy.net.pair_encoder(histories), rtol=0, atol=2e-6
    )

    params = list(policy.net.parameters())
    fast = torch.autograd.grad(policy.mean_action(histories).square().sum(), params)
    plain = torch.autograd.grad(reference.square().sum(), params)
    for a, b in zip(fast, plain, strict=True):
        assert (a - b).norm() <= 1e-5 * b.norm()


def test_the_central_value_is_its_tanh_network(sigmoid_form):
    torch.manual_seed(2)
    value = CentralValueNet(state_dim=30)
    states = torch.randn(50, 30)
    torch.testing.assert_close(
        value.normalized(states), value.net(states).squeeze(-1), rtol=0, atol=1e-6
    )


def test_second_derivatives_match_the_tanh_network(sigmoid_form):
    """TRPO's Fisher-vector products differentiate the policy twice."""
    torch.manual_seed(3)
    policy = HistoryPolicy(history=2, pair_dim=11).double()
    with torch.no_grad():
        policy.net.head[-1].weight.normal_()
    histories = torch.randn(20, 2, 11, dtype=torch.float64)
    params = list(policy.net.parameters())
    vector = [torch.randn_like(p) for p in params]

    def hessian_vector(output: torch.Tensor) -> list[torch.Tensor]:
        grads = torch.autograd.grad(output.square().sum(), params, create_graph=True)
        along = sum((g * v).sum() for g, v in zip(grads, vector, strict=True))
        return torch.autograd.grad(along, params)

    fast = hessian_vector(policy.mean_action(histories))
    plain = hessian_vector(plain_tanh_net(policy.net, histories))
    for a, b in zip(fast, plain, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-11)


def test_by_default_the_cpu_runs_the_tanh_layers_as_they_are():
    """What a GPU runs, and what the reference runs' history-8 cells were trained with: the
    sigmoid form rounds differently and learns h8 differently (REPRODUCTION.md)."""
    torch.manual_seed(4)
    policy = HistoryPolicy(history=2, pair_dim=43)
    assert not policy.net.in_sigmoid_form()
    histories = torch.randn(16, 2, 43)
    value = CentralValueNet(state_dim=30)
    states = torch.randn(50, 30)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # bit for bit: one thread splits each product one way only
    try:
        assert torch.equal(policy.mean_action(histories), plain_tanh_net(policy.net, histories))
        assert torch.equal(value.normalized(states), value.net(states).squeeze(-1))
    finally:
        torch.set_num_threads(threads)
