"""The update backends: the fast path equals autograd's definition on the paper's network as it
trains (float32, a batch collected from the swarm, the first layer's sparse inputs), a fast
path broken anywhere is caught, every path runs the layers the modules hold, and ``auto``
chooses as documented."""

import numpy as np
import pytest
import torch
from torch import nn

from swarmcomm.learn import TrainConfig, Trainer
from swarmcomm.learn.accelerate import forward
from swarmcomm.learn.accelerate import jacobian as jacobian_module
from swarmcomm.learn.accelerate.backend import FAST
from swarmcomm.learn.accelerate.jacobian import TrajectoryJacobian
from swarmcomm.learn.accelerate.sparse_inputs import split_rows
from swarmcomm.learn.accelerate.stages import Unsupported
from swarmcomm.learn.backends import choose_backend
from swarmcomm.learn.models.policy import HistoryPolicy, log_prob
from swarmcomm.learn.update.backend import AUTOGRAD
from swarmcomm.learn.update.trpo import gaussian_kl

TOLERANCE = 1e-5
"""The largest relative difference ``|fast - autograd| / |autograd|`` allowed for any update
quantity in float32 (measured: about 1e-7; a wrong slope or a dropped term gives 1e-2 and
more)."""


@pytest.fixture(scope="module")
def collected():
    """A trainer after one iteration (its policy no longer at its near-zero start) and a batch
    it collected: pairs ``[T, B, 43]``, actions, advantages and value targets."""
    trainer = Trainer(
        TrainConfig(device="cpu", n_envs=4, episodes_per_iter=4, episode_steps=100, seed=1)
    )
    trainer.iterate()
    (rollout,) = trainer.collect()
    steps = rollout.rewards.shape[0]
    pairs = torch.from_numpy(np.ascontiguousarray(rollout.histories[:, :, :, -1]))
    pairs = pairs.reshape(steps, -1, trainer.env.pair_dim)
    actions = torch.from_numpy(rollout.actions).reshape(steps, -1, 2)
    g = torch.Generator().manual_seed(0)
    advantages = torch.randn(pairs.shape[:2], generator=g)
    targets = torch.randn(pairs.shape[:2], generator=g)
    return trainer, pairs, actions, advantages, targets


def relative(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).norm() / b.norm().clamp_min(1e-30))


def fast_path_errors(trainer: Trainer, pairs, actions, advantages, targets) -> dict[str, float]:
    """Every update quantity by the fast path against autograd's: relative differences."""
    policy, value = trainer.policy, trainer.value
    fast, auto = FAST.linearize(policy, pairs), AUTOGRAD.linearize(policy, pairs)
    gradient = auto.surrogate_gradient(actions, advantages)
    vector = torch.randn(gradient.shape, generator=torch.Generator().manual_seed(1))
    errors = {
        "means": relative(fast.old.loc, auto.old.loc),
        "entropy": relative(fast.old.entropy().sum(-1).mean(), auto.old.entropy().sum(-1).mean()),
        "surrogate gradient": relative(fast.surrogate_gradient(actions, advantages), gradient),
        "fisher product": relative(
            fast.fisher_product(0.1)(vector), auto.fisher_product(0.1)(vector)
        ),
    }
    stepped = [p.detach().clone() for p in policy.parameters()]  # a line-search step away
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.01 * torch.randn(p.shape, generator=torch.Generator().manual_seed(2)))
    try:
        dists = FAST.distribution(policy, pairs), AUTOGRAD.distribution(policy, pairs)
        kls = [gaussian_kl(auto.old, dist) for dist in dists]
        surrogates = [
            (torch.exp(log_prob(d, actions) - log_prob(auto.old, actions)) * advantages).mean()
            for d in dists
        ]
        errors["kl"] = relative(*kls)
        errors["surrogate"] = relative(*surrogates)
    finally:
        with torch.no_grad():
            for p, old in zip(policy.parameters(), stepped, strict=True):
                p.copy_(old)
    losses, grads = [], []
    for backend in (FAST, AUTOGRAD):
        losses.append(backend.value_gradients(value, pairs, targets))
        grads.append(torch.cat([p.grad.reshape(-1) for p in value.parameters()]))
    errors["value error"] = relative(*losses)
    errors["value gradient"] = relative(*grads)
    return errors


def test_the_batch_is_what_the_first_layer_really_sees(collected):
    _, pairs, *_ = collected
    assert pairs.dtype == torch.float32 and pairs.shape[-1] == 43
    assert split_rows(pairs.reshape(-1, 43)) is not None  # the sparse products are taken


def test_every_update_quantity_of_the_fast_path_is_autograds(collected):
    errors = fast_path_errors(*collected)
    assert max(errors.values()) < TOLERANCE, errors


def _slope_of_one(g, y, in_place):
    return g  # as if the tanh were the identity: a wrong derivative


def _no_slope_in_reverse(original):
    def patched(g, y, in_place):
        return g if not in_place else original(g, y, in_place)

    return patched


BREAKS = {
    "a wrong tanh slope": lambda mp: mp.setattr(
        jacobian_module, "_times_tanh_slope", _slope_of_one
    ),
    "the slope dropped from the first reverse step": lambda mp: mp.setattr(
        jacobian_module,
        "_times_tanh_slope",
        _no_slope_in_reverse(jacobian_module._times_tanh_slope),
    ),
    "a dropped padding term": lambda mp: mp.setattr(
        TrajectoryJacobian,
        "_windows_transposed",
        _without_padding(TrajectoryJacobian._windows_transposed),
    ),
}


def _without_padding(original):
    def patched(jacobian, windows):
        rows = original(jacobian, windows)
        rows[-1] = 0  # the padding row's cotangent
        return rows

    return patched


@pytest.mark.parametrize("break_it", list(BREAKS))
def test_a_broken_fast_path_is_caught(collected, break_it, monkeypatch):
    BREAKS[break_it](monkeypatch)
    errors = fast_path_errors(*collected)
    assert max(errors.values()) > 100 * TOLERANCE, errors


def _paths(net: nn.Module, pairs: torch.Tensor) -> dict[str, object]:
    """Every way the code evaluates a history network, as thunks."""
    windows = pairs[:8].unsqueeze(-2).expand(-1, -1, net.history, -1).contiguous()
    dense = pairs + 1.0  # no zero left: the dense products

    def no_grad(f):
        def run():
            with torch.no_grad():
                return f()

        return run

    return {
        "forward": lambda: net(windows).detach(),
        "forward without autograd": no_grad(lambda: net(windows)),
        "trajectories": lambda: net.forward_trajectories(pairs).detach(),
        "trajectories without autograd": no_grad(lambda: net.forward_trajectories(pairs)),
        "fast forward": lambda: forward.forward(net, windows),
        "fast trajectories, sparse inputs": lambda: forward.forward_trajectories(net, pairs),
        "fast trajectories, dense inputs": lambda: forward.forward_trajectories(net, dense),
        "fast actor": lambda: forward.episode_actor(net).mean_action(windows),
        "jacobian": lambda: TrajectoryJacobian(net, pairs).outputs,
    }


@pytest.mark.parametrize("where", ["pair_encoder", "head"])
def test_every_path_runs_the_layers_the_stacks_hold(collected, where):
    """Swap one activation: every path's output changes (to an identity, which the fast path
    implements), or the fast path refuses (a ReLU, which it does not): none computes the stack
    that was there before."""
    _, pairs, *_ = collected
    torch.manual_seed(0)
    net = HistoryPolicy(2, 43).net
    with torch.no_grad():
        nn.init.normal_(net.head[-1].weight)  # outputs of a size that shows every change
    before = {name: run() for name, run in _paths(net, pairs).items()}
    stack = getattr(net, where)
    stack[1] = nn.Identity()
    for name, run in _paths(net, pairs).items():
        assert not torch.allclose(run(), before[name]), name
    stack[1] = nn.ReLU()
    for name, run in _paths(net, pairs).items():
        if name.startswith(("fast", "jacobian")):
            with pytest.raises(Unsupported, match=rf"{where}\[1\] is ReLU"):
                run()
        else:
            assert not torch.allclose(run(), before[name]), name


def test_auto_takes_the_fast_path_where_it_is_supported_and_autograd_elsewhere():
    for network, expected in (
        ("history", "fast"),
        ("history-relu", "autograd"),
        ("history-layernorm", "autograd"),
        ("history-concat", "autograd"),
    ):
        policy = HistoryPolicy(2, 43, network=network)
        backend, reason = choose_backend("auto", policy, None, network)
        assert backend.name == expected, reason
        assert choose_backend("autograd", policy)[0] is AUTOGRAD


@pytest.mark.parametrize("network", ["history-relu", "history-layernorm"])
def test_fast_refuses_a_network_it_does_not_support_in_one_line(network):
    policy = HistoryPolicy(2, 43, network=network)
    with pytest.raises(Unsupported) as refused:
        choose_backend("fast", policy, None, network)
    message = str(refused.value)
    assert "\n" not in message and network in message
    assert ("ReLU" if network == "history-relu" else "LayerNorm") in message


@pytest.mark.parametrize("network", ["history-relu", "history-layernorm"])
def test_auto_trains_the_variants_exactly_as_autograd(network):
    """``auto`` picks autograd for a network the fast path does not support: the same
    parameters after 3 iterations, bit for bit."""
    trained = []
    for backend in ("auto", "autograd"):
        config = TrainConfig(
            network=network,
            update_backend=backend,
            device="cpu",
            n_envs=2,
            episodes_per_iter=2,
            episode_steps=40,
            seed=5,
        )
        trainer = Trainer(config)
        assert trainer.backend is AUTOGRAD
        for _ in range(3):
            trainer.iterate()
        policy, value = trainer.policy.state_dict(), trainer.value.state_dict()
        trained.append({**{f"policy.{k}": v for k, v in policy.items()}, **value})
    auto, autograd = trained
    assert all(torch.equal(auto[name], autograd[name]) for name in autograd)
