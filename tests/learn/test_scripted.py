import numpy as np
import pytest

from swarmcomm import make_env
from swarmcomm.learn import TrainConfig
from swarmcomm.learn.evaluate import evaluate_chain, evaluate_random
from swarmcomm.learn.scripted import ChainController, chain_slots
from swarmcomm.tasks import link_reward
from swarmcomm.tasks.link import place_link_points


def test_chain_slots_use_the_fewest_relays_whose_hops_fit(rng):
    points = place_link_points(rng, 200, 1.0)
    reach = 0.18
    slots, used, needed = chain_slots(points, 10, reach)
    for arena in range(200):
        chain = np.concatenate([points[arena, :1], slots[arena, used[arena]], points[arena, 1:]])
        hops = np.linalg.norm(np.diff(chain, axis=0), axis=-1)
        assert used[arena].sum() == needed[arena] <= 10
        assert hops.max() <= reach + 1e-12
        # one relay fewer, evenly spread, would need a hop longer than the reach
        span = np.linalg.norm(points[arena, 1] - points[arena, 0])
        assert span / needed[arena] > reach


def test_chain_controller_links_every_arena_and_holds_the_link():
    env = make_env("link", "2dsp", history=2, n_envs=6, seed=3, episode_steps=300)
    controller = ChainController(env)
    obs = env.reset()
    linked = []
    for _ in range(150):
        obs, reward, _, _ = env.step(controller(obs))
        linked.append(reward > 0)
    np.testing.assert_array_equal(link_reward(env.positions, env.points, 0.2) > 0, True)
    assert np.mean(linked[-50:]) == 1.0  # held, not just touched


def test_chain_is_an_upper_bound_far_above_random():
    config = TrainConfig(task="link", protocol="2dsp", episode_steps=200)
    chain = evaluate_chain(config, 10, episodes=4)
    random = evaluate_random(config, 10, episodes=4)
    assert chain["linked"] > 0.8 > 0.1 > random["linked"]
    assert chain["link_quality"] > 0.75  # a nearly straight chain: d_sp close to d_opt


def test_chain_controller_needs_the_link_task():
    with pytest.raises(ValueError, match="needs the link task"):
        ChainController(make_env("edge", "2d", history=2))
