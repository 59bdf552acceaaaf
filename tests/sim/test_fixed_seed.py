"""A fixed seed gives the observations, rewards and poses it gave when they were recorded
(tests/sim/data, before the simulator's kernels were compiled), within float rounding: faster
code must simulate the same swarm."""

from pathlib import Path

import numpy as np
import pytest

from swarmcomm import make_env

RECORDED = Path(__file__).parent / "data" / "fixed_seed_observations.npz"


@pytest.mark.parametrize(
    ("task", "protocol", "radius"), [("edge", "2d", 0.2), ("link", "2dsp", 0.24)]
)
def test_a_fixed_seed_simulates_the_recorded_swarm(task, protocol, radius):
    recorded = np.load(RECORDED)
    env = make_env(task, protocol, 2, n_envs=3, seed=0, radius=radius)
    env.reset()
    rng = np.random.default_rng(1)
    for t in range(1, 31):
        action = rng.uniform(-1, 1, size=(3, 10, 2)).astype(np.float32)
        obs, reward, _, _ = env.step(action)
        if t in (1, 10, 30):
            np.testing.assert_allclose(env.positions, recorded[f"{task}_positions_{t}"], atol=1e-9)
            np.testing.assert_allclose(obs[:, :, -1], recorded[f"{task}_obs_{t}"], atol=1e-5)
            np.testing.assert_allclose(reward, recorded[f"{task}_reward_{t}"], rtol=1e-6)
