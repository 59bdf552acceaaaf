"""The link task's departures from the paper: each off by default, each doing what it says."""

import numpy as np
import pytest
import torch

from swarmcomm import make_env
from swarmcomm.learn import TrainConfig, Trainer
from swarmcomm.learn.trainer import RunningMoments
from swarmcomm.protocols import encode_path_length, shortest_path_lengths

LINK = TrainConfig(
    task="link", protocol="2dsp", n_envs=2, episodes_per_iter=4, episode_steps=30, iterations=2
)


def test_defaults_are_the_paper():
    config = TrainConfig()
    assert (config.critic, config.obs_norm, config.skip_unrewarded) == ("local", False, False)


def test_global_state_holds_poses_points_and_shortest_paths(rng):
    env = make_env("link", "2dsp", history=2, n_envs=3, n_agents=6, seed=1, arena_size=1.25)
    env.reset()
    env.step(rng.uniform(-1, 1, (3, 6, 2)))
    state = env.global_state()
    assert state.shape == (3, env.state_dim) == (3, 4 * 6 + 2 * 2 + 6 * 2)
    poses = state[:, :24].reshape(3, 6, 4)
    np.testing.assert_allclose(poses[..., :2], env.positions / 1.25, atol=1e-6)
    np.testing.assert_allclose(poses[..., 2], np.cos(env.angles), atol=1e-6)
    np.testing.assert_allclose(state[:, 24:28].reshape(3, 2, 2), env.points / 1.25, atol=1e-6)
    lengths = shortest_path_lengths(env.positions, env.points, 0.2)
    np.testing.assert_allclose(state[:, 28:], encode_path_length(lengths, 0.2).reshape(3, -1))


def test_central_critic_gives_every_robot_of_an_arena_its_arenas_value():
    trainer = Trainer(LINK.with_overrides(critic="central"))
    (rollout,) = trainer.collect()
    assert rollout.states.shape == (30, 4, trainer.env.state_dim)
    assert rollout.final_states.shape == (4, trainer.env.state_dim)
    pairs = torch.from_numpy(rollout.histories[:, :, :, -1]).reshape(30, 40, -1)
    inputs, values, last = trainer._values([rollout], pairs)
    per_robot = values.reshape(30, 4, 10)
    assert torch.equal(per_robot, per_robot[:, :, :1].expand_as(per_robot))
    assert last.shape == (40,)
    metrics = trainer.iterate()
    assert np.isfinite(metrics["value_loss"]) and metrics["step_accepted"] in (0.0, 1.0)


def test_running_moments_match_numpy(rng):
    data = rng.normal(3.0, 2.0, size=(1000, 5))
    moments = RunningMoments(5)
    for chunk in np.split(data, [100, 350, 999]):
        moments.update(torch.from_numpy(chunk))
    np.testing.assert_allclose(moments.mean.numpy(), data.mean(0), rtol=1e-9)
    np.testing.assert_allclose(moments.var.numpy(), data.var(0), rtol=1e-9)


def test_obs_norm_standardizes_both_networks_inputs_and_survives_a_checkpoint():
    trainer = Trainer(LINK.with_overrides(obs_norm=True))
    trainer.iterate()
    net = trainer.policy.net
    assert trainer.input_moments.count == 30 * 4 * 10
    torch.testing.assert_close(net.input_mean, trainer.input_moments.mean.float())
    torch.testing.assert_close(trainer.value.net.input_std, trainer.input_moments.std.float())
    assert float(net.input_clip) == 5.0
    resumed = Trainer(trainer.config)
    resumed.load_state_dict(trainer.state_dict())
    torch.testing.assert_close(resumed.policy.net.input_mean, net.input_mean)
    assert resumed.input_moments.count == trainer.input_moments.count


def test_paper_networks_see_raw_inputs():
    net = Trainer(LINK).policy.net
    pairs = torch.full((3, net.pair_dim), 50.0)  # far beyond the +-5 clip of obs_norm
    torch.testing.assert_close(net.encode(pairs), net.pair_encoder(pairs))


@pytest.mark.parametrize("skip", [False, True])
def test_skip_unrewarded_leaves_the_policy_alone_on_a_batch_without_reward(skip):
    # 30 steps from random placements: no link forms, every reward is 0.
    trainer = Trainer(LINK.with_overrides(skip_unrewarded=skip, seed=3))
    before = [p.detach().clone() for p in trainer.policy.parameters()]
    metrics = trainer.iterate()
    assert metrics["rewarded_fraction"] == 0.0
    after = trainer.policy.parameters()
    unchanged = all(torch.equal(a, b) for a, b in zip(before, after, strict=True))
    assert unchanged is skip
    assert metrics["update_skipped"] == float(skip)
    assert metrics["policy_std"] == pytest.approx(np.exp(LINK.init_log_std), rel=0.05)


def test_rewarded_fraction_counts_rewarded_arena_steps():
    trainer = Trainer(TrainConfig(n_envs=2, episodes_per_iter=2, episode_steps=20))
    (rollout,) = trainer.collect()
    metrics = trainer.update([rollout])
    assert metrics["rewarded_fraction"] == pytest.approx((rollout.rewards != 0).mean())
    assert 0 < metrics["rewarded_fraction"] <= 1  # the edge task rewards most steps


def test_bad_departure_values_are_refused():
    with pytest.raises(ValueError, match="critic must be one of local, central"):
        TrainConfig(critic="global")
    with pytest.raises(ValueError, match="obs_norm must be true or false"):
        TrainConfig(obs_norm=1)
