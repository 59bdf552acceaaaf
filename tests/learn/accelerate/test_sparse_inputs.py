"""The first layer's products through `SplitRows` on pairs that are mostly zeros: the forward
products are the dense ones bit for bit, the weight's gradient equal to rounding, and the
networks' passes take them only where they apply."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from swarmcomm import make_env
from swarmcomm.env import ACT_DIM
from swarmcomm.learn import HistoryPolicy
from swarmcomm.learn.accelerate import forward
from swarmcomm.learn.accelerate.backend import FAST
from swarmcomm.learn.accelerate.jacobian import TrajectoryJacobian
from swarmcomm.learn.accelerate.sparse_inputs import split_rows
from swarmcomm.learn.accelerate.tanh import linear_tanh
from swarmcomm.learn.models.value import ValueNet

DENSE_COLUMNS = 11


def mostly_zero_rows(n: int, dim: int, density: float = 0.05, seed: int = 0) -> torch.Tensor:
    """``[n, dim]`` float32: `DENSE_COLUMNS` columns of readings, then histogram-like bins of
    which ``density`` hold a count."""
    g = torch.Generator().manual_seed(seed)
    rows = torch.rand(n, dim, generator=g) + 0.05
    rows[:, DENSE_COLUMNS:] *= torch.rand(n, dim - DENSE_COLUMNS, generator=g) < density
    return rows


def layer(dim: int, out: int = 128, seed: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    torch.manual_seed(seed)
    linear = torch.nn.Linear(dim, out)
    return linear.weight.detach(), linear.bias.detach()


@pytest.mark.parametrize("task, protocol", [("edge", "2d"), ("link", "2dsp")])
def test_an_environments_pairs_are_split_after_the_action_and_the_ir_readings(task, protocol):
    env = make_env(task, protocol, history=2, n_envs=4)
    pairs = [env.reset()[..., -1, :]]
    for _ in range(30):
        actions = np.random.default_rng(0).uniform(-1, 1, (4, env.n_agents, ACT_DIM))
        pairs.append(env.step(actions.astype(np.float32))[0][..., -1, :])
    rows = torch.from_numpy(np.concatenate(pairs).reshape(-1, env.pair_dim))
    split = split_rows(rows)
    assert split is not None
    assert split.split == ACT_DIM + env.spec.n_beams


def test_inputs_that_are_not_mostly_zeros_take_the_dense_products():
    rows = mostly_zero_rows(500, 43)
    assert split_rows(rows) is not None
    assert split_rows(mostly_zero_rows(500, 43, density=0.5)) is None
    assert split_rows(rows.double()) is None
    assert split_rows(rows[:, ::2]) is None  # not contiguous
    assert split_rows((rows - rows.mean(0)) / rows.std(0)) is None  # standardized: no zeros


@pytest.mark.parametrize("dim", [43, 85])
def test_the_forward_products_are_the_dense_ones_bit_for_bit(dim):
    rows = mostly_zero_rows(4001, dim)
    weight, bias = layer(dim)
    split = split_rows(rows)
    assert torch.equal(split.linear(weight, bias, with_tanh=True), linear_tanh(rows, weight, bias))
    assert torch.equal(split.linear(weight, bias), F.linear(rows, weight, bias))
    piece = split.rows(1000, 3001)
    out = torch.empty(2001, 128)
    piece.linear(weight, bias, out=out, with_tanh=True)
    assert torch.equal(out, linear_tanh(rows[1000:3001], weight, bias))


def test_the_weight_gradient_is_the_dense_one_to_rounding():
    rows = mostly_zero_rows(4001, 43)
    g = torch.randn(4001, 128, generator=torch.Generator().manual_seed(3))
    split = split_rows(rows)
    total_t = torch.zeros(43, 128)
    split.rows(0, 2000).add_weight_gradient_t(total_t, g[:2000])
    split.rows(2000, 4001).add_weight_gradient_t(total_t, g[2000:])
    expected = rows.double().t() @ g.double()
    torch.testing.assert_close(total_t.double(), expected, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("rows", [4096, 300], ids=["one-piece", "pieces-of-300"])
def test_the_networks_passes_on_mostly_zero_pairs_are_the_dense_ones(rows, monkeypatch):
    """The policy's trajectory forward and its Jacobian's products (`TrajectoryJacobian`) on
    mostly-zero pairs: the outputs and ``J v`` as with the dense products, bit for bit, and
    ``J^T u`` equal to rounding (the first weight's gradient sums in another order)."""
    monkeypatch.setattr("swarmcomm.learn.accelerate.jacobian.JACOBIAN_ROWS", rows)
    torch.manual_seed(0)
    policy = HistoryPolicy(2, 43)
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.1 * torch.randn_like(p))
    pairs = mostly_zero_rows(60 * 12, 43).view(60, 12, 43)
    tangents = [torch.randn_like(p) for p in policy.net.parameters()]
    cotangent = torch.randn(60, 12, 2)

    def passes():
        with torch.no_grad():
            jacobian = TrajectoryJacobian(policy.net, pairs)
            outputs = forward.forward_trajectories(policy.net, pairs)
            return jacobian.outputs, outputs, jacobian.jvp(tangents), jacobian.vjp(cotangent)

    outputs, forwards, jv, jtu = passes()
    monkeypatch.setattr("swarmcomm.learn.accelerate.sparse_inputs.MAX_SPARSE_DENSITY", -1.0)
    dense_outputs, dense_forward, dense_jv, dense_jtu = passes()
    assert torch.equal(outputs, dense_outputs)
    assert torch.equal(forwards, dense_forward)
    assert torch.equal(jv, dense_jv)
    for grad, dense_grad in zip(jtu, dense_jtu, strict=True):
        torch.testing.assert_close(grad, dense_grad, rtol=1e-5, atol=1e-6)


def test_the_value_fits_error_on_mostly_zero_pairs_is_the_dense_one(monkeypatch):
    torch.manual_seed(0)
    value = ValueNet(2, 43)
    pairs = mostly_zero_rows(500 * 8, 43).view(500, 8, 43)
    targets = torch.randn(500, 8)
    loss = FAST.value_gradients(value, pairs, targets)
    grads = [p.grad.clone() for p in value.parameters()]
    monkeypatch.setattr("swarmcomm.learn.accelerate.sparse_inputs.MAX_SPARSE_DENSITY", -1.0)
    assert torch.equal(FAST.value_gradients(value, pairs, targets), loss)
    for param, grad in zip(value.parameters(), grads, strict=True):
        torch.testing.assert_close(param.grad, grad, rtol=1e-5, atol=1e-7)
