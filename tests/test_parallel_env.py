import numpy as np
from pettingzoo.test import parallel_api_test

from swarmcomm.parallel_env import SwarmParallelEnv


def test_passes_pettingzoo_parallel_api_test():
    env = SwarmParallelEnv("edge", "2d", history=2, n_agents=5)
    parallel_api_test(env, num_cycles=600)


def test_truncates_after_episode_and_shares_the_reward():
    env = SwarmParallelEnv("link", "2dsp", history=2, n_agents=4, episode_steps=5)
    obs, infos = env.reset(seed=3)
    assert set(obs) == {"robot_0", "robot_1", "robot_2", "robot_3"}
    for _ in range(5):
        actions = {agent: np.ones(2, dtype=np.float32) for agent in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        assert len(set(rewards.values())) == 1
    assert all(truncs.values()) and env.agents == []
