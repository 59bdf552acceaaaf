import torch

from swarmcomm.learn import gae


def test_gae_matches_hand_computed_values():
    gamma, lam = 0.9, 0.5
    rewards = torch.tensor([1.0, 0.0, 2.0])
    values = torch.tensor([0.5, 1.0, 1.5])
    last = torch.tensor(2.0)
    # deltas: r_t + gamma V_{t+1} - V_t
    d2 = 2.0 + 0.9 * 2.0 - 1.5  # 2.3
    d1 = 0.0 + 0.9 * 1.5 - 1.0  # 0.35
    d0 = 1.0 + 0.9 * 1.0 - 0.5  # 1.4
    a2 = d2
    a1 = d1 + gamma * lam * a2
    a0 = d0 + gamma * lam * a1
    advantages, returns = gae(rewards, values, last, gamma, lam)
    torch.testing.assert_close(advantages, torch.tensor([a0, a1, a2]))
    torch.testing.assert_close(returns, advantages + values)


def test_gae_with_lambda_one_is_the_discounted_return_minus_value():
    rewards = torch.rand(20, 3)
    values = torch.rand(20, 3)
    last = torch.rand(3)
    advantages, returns = gae(rewards, values, last, 0.99, 1.0)
    expected = torch.zeros(20, 3)
    running = last
    for t in reversed(range(20)):
        running = rewards[t] + 0.99 * running
        expected[t] = running
    torch.testing.assert_close(returns, expected)


def test_every_public_name_of_learn_is_what_it_names_after_all_imports():
    import types

    import swarmcomm.learn as learn
    import swarmcomm.learn.trainer  # noqa: F401 - imports every submodule that binds a name

    for name in learn.__all__:
        assert not isinstance(getattr(learn, name), types.ModuleType), name
