import io

import pytest
import torch

from swarmcomm.learn import TrainConfig, Trainer

CONFIG = TrainConfig(n_envs=2, episodes_per_iter=4, episode_steps=40, iterations=3)


def test_checkpoint_round_trip_continues_like_an_uninterrupted_run():
    straight = Trainer(CONFIG)
    expected = [straight.iterate() for _ in range(3)]

    first = Trainer(CONFIG)
    first.iterate()
    buffer = io.BytesIO()
    torch.save(first.state_dict(), buffer)
    buffer.seek(0)
    resumed = Trainer(CONFIG)
    resumed.load_state_dict(torch.load(buffer, weights_only=True))
    assert resumed.iteration == 1
    continued = [resumed.iterate() for _ in range(2)]
    for want, got in zip(expected[1:], continued, strict=True):
        for name in ("return_mean", "kl", "entropy", "value_loss", "env_steps"):
            # Equal up to float rounding (BLAS paths depend on memory layout).
            assert got[name] == pytest.approx(want[name], rel=1e-3), name


def test_iteration_collects_whole_episodes_from_every_robot():
    trainer = Trainer(CONFIG)
    rollout = trainer.collect()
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
