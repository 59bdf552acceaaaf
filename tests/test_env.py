import numpy as np
import pytest

from swarmcomm import make_env
from swarmcomm.protocols import HistogramConfig, available_protocols, neighbor_histogram_2d
from swarmcomm.sim import COLIAS
from swarmcomm.tasks import available_tasks, edge_reward, link_reward

# The built-in protocols' observation sizes (9 IR readings + features) at the default 4 x 8 bins.
PAPER_OBS_SIZES = {
    "sensor": 9,
    "d": 9 + 4,
    "b": 9 + 8,
    "1d": 9 + 12,
    "2d": 9 + 32,
    "2dsp": 9 + 2 * 37,
    "2dsp-count": 9 + 2 * 37 + 32,
    "2dsp-nopath": 9 + 2 * 37,
}


def task_for(protocol: str) -> str:
    """A registered task that has as many points of interest as the protocol reads."""
    points = available_protocols()[protocol].points
    return next(name for name, task in available_tasks().items() if task.n_points == points)


@pytest.mark.parametrize("protocol", list(available_protocols()))
def test_observation_shapes_for_every_protocol(protocol):
    env = make_env(task_for(protocol), protocol, history=3, n_envs=2, n_agents=7)
    size = COLIAS.n_beams + available_protocols()[protocol].size(HistogramConfig())
    obs = env.reset()
    assert obs.shape == (2, 7, 3, 2 + size)
    assert obs.dtype == np.float32
    obs, reward, done, info = env.step(np.zeros((2, 7, 2)))
    assert obs.shape == (2, 7, 3, 2 + size)
    assert reward.shape == (2,) and done.shape == (2,)
    assert np.isfinite(obs).all()


@pytest.mark.parametrize("protocol", list(PAPER_OBS_SIZES))
def test_the_built_in_protocols_have_the_sizes_of_their_definition(protocol):
    env = make_env(task_for(protocol), protocol, history=2, n_envs=1)
    assert env.obs_dim == PAPER_OBS_SIZES[protocol]


def test_history_window_is_zero_padded_then_shifts():
    env = make_env("edge", "2d", history=3, n_envs=1)
    obs0 = env.reset()
    assert (obs0[:, :, :2] == 0).all()  # padding
    assert (obs0[:, :, 2, :2] == 0).all()  # no previous action yet
    a1 = np.full((1, 10, 2), 0.5, dtype=np.float32)
    obs1, *_ = env.step(a1)
    np.testing.assert_array_equal(obs1[:, :, 1], obs0[:, :, 2])
    np.testing.assert_array_equal(obs1[:, :, 2, :2], a1)
    a2 = -a1
    obs2, *_ = env.step(a2)
    np.testing.assert_array_equal(obs2[:, :, :2], obs1[:, :, 1:])
    np.testing.assert_array_equal(obs2[:, :, 2, :2], a2)


def test_observation_and_reward_match_the_pure_functions(rng):
    env = make_env("edge", "2d", history=2, n_envs=3)
    env.reset()
    obs, reward, _, _ = env.step(rng.uniform(-1, 1, size=(3, 10, 2)))
    hist = neighbor_histogram_2d(env.positions, env.angles, 0.2)
    np.testing.assert_allclose(obs[:, :, -1, 2 + 9 :], hist.reshape(3, 10, 32))
    np.testing.assert_allclose(reward, edge_reward(env.positions))

    link = make_env("link", "2dsp", history=2, n_envs=3)
    link.reset()
    _, reward, _, info = link.step(rng.uniform(-1, 1, size=(3, 10, 2)))
    np.testing.assert_allclose(reward, link_reward(link.positions, link.points, 0.2), rtol=1e-6)
    assert set(info["metrics"]) == {"linked", "link_quality"}


def test_episode_ends_after_500_steps_and_resets_itself():
    env = make_env("edge", "2d", history=2, n_envs=2)
    env.reset()
    total = np.zeros(2)
    for t in range(500):
        obs, reward, done, info = env.step(np.ones((2, 10, 2)))
        total += reward
        if t < 499:
            assert not done.any() and "episode" not in info
    assert done.all()
    np.testing.assert_allclose(info["episode"]["return"], total)
    assert set(info["episode"]) >= {"env_ids", "return", "length", "edges", "too_close"}
    assert (obs[:, :, 0] == 0).all()  # the new episode's padded history
    assert info["final_obs"].shape == (2, 10, 2, 43)
    assert info["final_obs"][:, :, 0].any()  # the finished episode's last window


def test_placement_arguments_and_determinism():
    positions = np.array([[[0.1 + 0.08 * i, 0.5] for i in range(10)]])
    env = make_env("edge", "2d", history=2)
    env.reset(positions=positions, angles=np.zeros((1, 10)))
    np.testing.assert_allclose(env.positions, positions)

    def rollout(seed):
        env = make_env("link", "2dsp", history=2, n_envs=2, seed=seed)
        obs = [env.reset()]
        rng = np.random.default_rng(0)
        for _ in range(20):
            obs.append(env.step(rng.uniform(-1, 1, size=(2, 10, 2)))[0])
        return np.stack(obs), env.points.copy()

    (o1, p1), (o2, p2), (o3, _) = rollout(1), rollout(1), rollout(2)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(p1, p2)
    assert not np.array_equal(o1, o3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"task": "chain"}, "allowed: edge, link"),
        ({"protocol": "3d"}, "allowed: sensor, d, b, 1d, 2d, 2dsp"),
        ({"history": 0}, "history"),
        ({"n_agents": -1}, "n_agents"),
        ({"radius": 0.0}, "radius"),
        ({"protocol": "2dsp"}, "allowed tasks: link"),
        ({"speed": 3}, "unknown parameter"),
    ],
)
def test_bad_input_raises_value_error_naming_allowed_values(kwargs, message):
    args = {"task": "edge", "protocol": "2d", "history": 2, **kwargs}
    with pytest.raises(ValueError, match=message):
        make_env(**args)


def test_bad_placements_raise():
    env = make_env("edge", "2d", history=2)
    with pytest.raises(ValueError, match="positions must have shape"):
        env.reset(positions=np.zeros((1, 9, 2)))
    with pytest.raises(ValueError, match="positions must lie in"):
        env.reset(positions=np.full((1, 10, 2), 1.5))
    with pytest.raises(ValueError, match="no points"):
        env.reset(points=np.zeros((1, 2, 2)))


def test_bad_action_shape_and_step_before_reset():
    env = make_env("edge", "2d", history=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((1, 10, 2)))
    env.reset()
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((10, 2)))


def test_render_returns_an_rgb_frame():
    for task, protocol in [("edge", "2d"), ("link", "2dsp")]:
        env = make_env(task, protocol, history=2)
        env.reset()
        frame = env.render(size=200)
        assert frame.shape == (200, 200, 3) and frame.dtype == np.uint8
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4
