import torch

from swarmcomm.learn import HistoryPolicy, ValueNet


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
