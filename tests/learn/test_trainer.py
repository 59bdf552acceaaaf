import io

import pytest
import torch

from swarmcomm.learn import TrainConfig, Trainer

CONFIG = TrainConfig(n_envs=2, episodes_per_iter=4, episode_steps=40, iterations=3)


TIMES = ("agent_steps_per_s", "time_collect_s", "time_update_s")


@pytest.mark.parametrize(
    "config",
    [
        CONFIG,
        CONFIG.with_overrides(n_agents=40),
        CONFIG.with_overrides(n_agents=(5, 40)),
        CONFIG.with_overrides(task="pursuit", protocol="2d-point"),
    ],
    ids=["10-robots", "40-robots-in-contact", "5-and-40-robots", "pursuit-an-evader-that-moves"],
)
def test_checkpoint_round_trip_continues_exactly_like_an_uninterrupted_run(config):
    """Bit for bit: a crowded arena ends its episodes with robots in contact, and nothing of
    the physics (Chipmunk's cached contacts, its collision tree) may carry into the next."""
    straight = Trainer(config)
    expected = [straight.iterate() for _ in range(3)]

    first = Trainer(config)
    first.iterate()
    buffer = io.BytesIO()
    torch.save(first.state_dict(), buffer)
    buffer.seek(0)
    resumed = Trainer(config)
    resumed.load_state_dict(torch.load(buffer, weights_only=True))
    assert resumed.iteration == 1
    continued = [resumed.iterate() for _ in range(2)]
    for want, got in zip(expected[1:], continued, strict=True):
        assert {k: v for k, v in got.items() if k not in TIMES} == {
            k: v for k, v in want.items() if k not in TIMES
        }
    for want, got in zip(straight.policy.parameters(), resumed.policy.parameters(), strict=True):
        assert torch.equal(want, got)


def test_iteration_collects_whole_episodes_from_every_robot():
    trainer = Trainer(CONFIG)
    (rollout,) = trainer.collect()  # one swarm size
    assert rollout.histories.shape[:3] == (40, 4, 10)  # steps x episodes x robots
    assert rollout.episode_returns.shape == (4,)
    metrics = trainer.iterate()
    assert metrics["env_steps"] == 2 * 4 * 40  # two collections of 4 episodes x 40 steps


def test_non_finite_training_is_reported():
    trainer = Trainer(CONFIG)
    with torch.no_grad():
        trainer.policy.log_std.fill_(float("nan"))
    with pytest.raises(
        FloatingPointError, match="training diverged at iteration 0: non-finite network parameters"
    ):
        trainer.iterate()


def test_non_finite_metrics_are_reported_with_their_names():
    trainer = Trainer(CONFIG)
    with pytest.raises(FloatingPointError, match=r"iteration 3: non-finite metrics \['kl'\]"):
        trainer.iteration = 3
        trainer._check_finite({"kl": float("inf"), "return_mean": 1.0})
