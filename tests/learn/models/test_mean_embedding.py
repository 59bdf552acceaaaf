"""The mean-embedding networks over neighbour sets: free of the neighbours' order and of the
padding, exact over whole trajectories and step by step, runnable at any swarm size, and
refused on a protocol they cannot read."""

import math

import numpy as np
import pytest
import torch

from swarmcomm.env import make_env
from swarmcomm.learn import HistoryPolicy, TrainConfig
from swarmcomm.learn.models.history import IncrementalActor
from swarmcomm.learn.models.mean_embedding import RadialBasis
from swarmcomm.learn.models.policy import trajectory_outputs, windows_of

SET_NETWORKS = pytest.mark.parametrize("network", ["me-nn", "me-rbf", "concat-k"])
MEANS = pytest.mark.parametrize("network", ["me-nn", "me-rbf"])


def policy_for(env, network: str) -> HistoryPolicy:
    torch.manual_seed(0)
    history, pair_dim = env.observation_shape
    return HistoryPolicy(history, pair_dim, network=network, neighbours=env.neighbour_rows)


def observed(n_agents: int = 10, steps: int = 4, protocol: str = "set", task: str = "edge"):
    env = make_env(task, protocol, history=2, n_envs=2, n_agents=n_agents, episode_steps=20)
    obs, rng = env.reset(), np.random.default_rng(0)
    for _ in range(steps):
        obs, *_ = env.step(rng.uniform(-1, 1, (2, n_agents, 2)).astype(np.float32))
    return env, torch.from_numpy(obs)


def shuffled_rows(windows: torch.Tensor, layout, perm: torch.Tensor) -> torch.Tensor:
    """The same windows with every pair's neighbour rows (and their mask) reordered."""
    own, k, f = layout.own, layout.rows, layout.row_dim
    rows = windows[..., own : own + k * f].unflatten(-1, (k, f))[..., perm, :]
    mask = windows[..., own + k * f :][..., perm]
    return torch.cat([windows[..., :own], rows.flatten(start_dim=-2), mask], dim=-1)


@MEANS
def test_a_mean_does_not_depend_on_the_order_of_the_neighbours(network):
    env, windows = observed()
    policy = policy_for(env, network)
    perm = torch.randperm(env.neighbour_rows.rows, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        before = policy.mean_action(windows)
        after = policy.mean_action(shuffled_rows(windows, env.neighbour_rows, perm))
    assert torch.allclose(before, after, atol=1e-6)


@SET_NETWORKS
def test_what_lies_in_the_padding_does_not_matter(network):
    env, windows = observed()
    layout = env.neighbour_rows
    policy = policy_for(env, network)
    own, k, f = layout.own, layout.rows, layout.row_dim
    mask = windows[..., own + k * f :]
    assert 0 < mask.sum() < mask.numel()  # some robots see some neighbours, none sees 32
    noisy = windows.clone()
    rows = noisy[..., own : own + k * f].unflatten(-1, (k, f))
    rows += torch.rand_like(rows) * (1 - mask).unsqueeze(-1)  # garbage in the padding only
    noisy[..., own : own + k * f] = rows.flatten(start_dim=-2)
    with torch.no_grad():
        assert torch.equal(policy.mean_action(noisy), policy.mean_action(windows))


@SET_NETWORKS
def test_trajectories_and_step_by_step_give_the_windows_outputs(network):
    env, _ = observed()
    policy = policy_for(env, network)
    pairs = torch.rand(7, 5, env.pair_dim).round()  # [T, B, D] of 0/1 values: masks included
    expected = policy.net(windows_of(pairs, 2))
    assert torch.allclose(trajectory_outputs(policy.net, pairs, 2), expected, atol=1e-6)
    actor, padded = IncrementalActor(policy.net), windows_of(pairs, 2)
    for t in range(7):
        assert torch.allclose(actor.mean_action(padded[t]), expected[t], atol=1e-6)


@SET_NETWORKS
def test_a_policy_for_ten_robots_acts_for_any_number(network):
    env, _ = observed(n_agents=10)
    policy = policy_for(env, network)
    for n in (3, 40):
        _, windows = observed(n_agents=n)
        with torch.no_grad():
            assert policy.mean_action(windows).shape == (2, n, 2)


def test_the_rbf_features_by_hand():
    phi = RadialBasis(row_dim=5, n_distance=3, n_bearing=4)
    d, bearing, turn = 0.3, 2.0, -1.0
    row = torch.tensor([[d, math.cos(bearing), math.sin(bearing), math.cos(turn), math.sin(turn)]])
    expected = []
    for mu_d in (0.0, 0.5, 1.0):
        for mu_b in (-math.pi, -math.pi / 2, 0.0, math.pi / 2):
            gap = (bearing - mu_b + math.pi) % (2 * math.pi) - math.pi
            w = math.exp(-0.5 * ((d - mu_d) / 0.5) ** 2) * math.exp(
                -0.5 * (gap / (math.pi / 2)) ** 2
            )
            expected += [w, w * math.cos(turn), w * math.sin(turn)]
    assert torch.allclose(phi(row)[0], torch.tensor(expected, dtype=torch.float32), atol=1e-6)


def test_a_set_network_on_a_histogram_protocol_is_refused_in_one_line():
    with pytest.raises(ValueError) as refused:
        TrainConfig(protocol="2d", network="me-nn")
    message = str(refused.value)
    assert "\n" not in message
    assert "network 'me-nn' cannot read protocol '2d'" in message
    assert "(set, set-sp, set-point)" in message
    TrainConfig(protocol="set", network="history")  # a vector network reads any protocol
    with pytest.raises(ValueError, match="k must be in 1..32"):
        env, _ = observed()
        HistoryPolicy(2, env.pair_dim, network="concat-k", network_options={"k": 40},
                      neighbours=env.neighbour_rows)  # fmt: skip


def test_me_nns_feature_map_is_one_relu_layer_of_64_unless_asked_otherwise():
    """The authors' public code maps each neighbour through one ReLU layer of 64 units."""
    env, _ = observed()

    def phi_widths(options: dict) -> list[int]:
        policy = HistoryPolicy(
            2, env.pair_dim, network="me-nn", network_options=options,
            neighbours=env.neighbour_rows,
        )  # fmt: skip
        linears = [m for m in policy.net.reduce.phi if isinstance(m, torch.nn.Linear)]
        return [m.out_features for m in linears]

    assert phi_widths({}) == [64]
    assert phi_widths({"layers": 2, "hidden": 32}) == [32, 32]
    with pytest.raises(ValueError, match="layers must be >= 1"):
        phi_widths({"layers": 0})
