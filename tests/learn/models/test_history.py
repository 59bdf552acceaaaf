from unittest.mock import patch

import numpy as np
import pytest
import torch

from swarmcomm.env import make_env
from swarmcomm.learn import HistoryPolicy, ValueNet
from swarmcomm.learn.models.history import IncrementalActor


def test_policy_is_equivariant_under_permuting_robots():
    torch.manual_seed(0)
    policy = HistoryPolicy(history=2, pair_dim=43)
    value = ValueNet(history=2, pair_dim=43)
    obs = torch.randn(3, 10, 2, 43)
    perm = torch.randperm(10)
    torch.testing.assert_close(policy.mean_action(obs[:, perm]), policy.mean_action(obs)[:, perm])
    torch.testing.assert_close(value(obs[:, perm]), value(obs)[:, perm])


def test_parameter_count_does_not_depend_on_swarm_size():
    policy = HistoryPolicy(history=2, pair_dim=43)
    count = sum(p.numel() for p in policy.parameters())
    for n in (1, 10, 100):
        assert policy.mean_action(torch.zeros(n, 2, 43)).shape == (n, 2)
    # 43 -> 128 -> 16 shared; 2 x 16 -> 64 -> 2; log-std 2
    assert count == (43 * 128 + 128) + (128 * 16 + 16) + (32 * 64 + 64) + (64 * 2 + 2) + 2


NETWORKS = pytest.mark.parametrize("network", ["history", "history-relu", "history-layernorm"])


@NETWORKS
def test_the_incremental_actor_acts_exactly_as_the_policy_on_every_steps_windows(network):
    """Collection acts with `IncrementalActor` (older pairs' embeddings kept from earlier steps);
    training recomputes the log-probabilities with the policy: the two must agree bit for bit,
    with and without input standardization."""
    for standardize in (False, True):
        env = make_env("edge", "2d", history=3, n_envs=2, episode_steps=6)
        torch.manual_seed(0)
        policy = HistoryPolicy(3, env.pair_dim, network=network)
        if standardize:
            policy.net.set_input_statistics(
                torch.rand(env.pair_dim), torch.rand(env.pair_dim) + 0.5, clip=2.0
            )
        actor = IncrementalActor(policy.net)
        obs, rng = env.reset(), np.random.default_rng(0)
        for _ in range(6):
            windows = torch.from_numpy(obs)
            with torch.no_grad():
                expected = policy.mean_action(windows)
            assert torch.equal(actor.mean_action(windows), expected)
            obs, *_ = env.step(rng.uniform(-1, 1, (2, env.n_agents, 2)).astype(np.float32))


@NETWORKS
def test_trajectories_in_pieces_without_autograd_equal_one_piece(network):
    """Without autograd `forward_trajectories` goes through the steps in cache-sized pieces;
    the outputs are those of the whole trajectories at once, exactly."""
    torch.manual_seed(0)
    net = HistoryPolicy(3, 43, network=network).net
    pairs = torch.randn(50, 30, 43)
    whole = net.forward_trajectories(pairs).detach()  # with autograd: one piece
    for samples in (30, 100, 450, 10**9):  # one step, several steps, an uneven last piece
        with patch("swarmcomm.learn.models.history.PIECE_SAMPLES", samples), torch.no_grad():
            assert torch.equal(net.forward_trajectories(pairs), whole)


def test_the_trajectory_distribution_keeps_its_scale_in_memory_with_the_same_floats():
    """The update takes logs of the scale element by element (log-densities, entropy, KL), which
    over a broadcast view of the two stds ran ten times slower; held in memory, the densities,
    the KL and every gradient are those of the broadcast scale, bit for bit."""
    torch.manual_seed(0)
    policy = HistoryPolicy(history=2, pair_dim=43)
    with torch.no_grad():
        policy.log_std.copy_(torch.tensor([-0.3, 0.2]))
    pairs, actions = torch.randn(40, 12, 43), torch.randn(40, 12, 2)
    dist = policy.trajectory_distribution(pairs)
    assert dist.scale.is_contiguous()
    broadcast = torch.distributions.Normal(
        dist.loc, policy.log_std.exp().expand_as(dist.loc), validate_args=False
    )
    old = torch.distributions.Normal(dist.loc.detach() + 0.01, dist.scale.detach() * 1.1)
    values = []
    for d in (dist, broadcast):
        objective = (
            d.log_prob(actions).sum(-1).mean()
            + d.entropy().sum(-1).mean()
            + torch.distributions.kl_divergence(old, d).sum(-1).mean()
        )
        grads = torch.autograd.grad(objective, list(policy.parameters()), retain_graph=True)
        values.append((objective, grads))
    (mine, my_grads), (theirs, their_grads) = values
    assert torch.equal(mine, theirs)
    assert all(torch.equal(a, b) for a, b in zip(my_grads, their_grads, strict=True))
