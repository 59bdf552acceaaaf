"""One policy trained on arenas of several swarm sizes in one batch (``n_agents`` a list or a
range)."""

import numpy as np
import pytest
from tests.helpers import client_for

from swarmcomm.cli import main
from swarmcomm.env import SwarmEnv
from swarmcomm.learn import TrainConfig, Trainer
from swarmcomm.learn.config import swarm_sizes
from swarmcomm.protocols import available_protocols, get_protocol
from swarmcomm.runs.registry import run_key
from swarmcomm.tasks import available_tasks

MIXED = TrainConfig(n_agents=(5, 20), n_envs=3, episodes_per_iter=6, episode_steps=20)


def test_a_range_doubles_from_its_low_end_and_ends_at_its_high_end():
    assert swarm_sizes("5-40") == (5, 10, 20, 40)
    assert swarm_sizes("5-30") == (5, 10, 20, 30)
    assert swarm_sizes("3-4") == (3, 4)
    assert swarm_sizes("7-7") == 7
    assert swarm_sizes("20,5,5") == (5, 20)  # distinct, smallest first
    assert swarm_sizes([40, 10]) == (10, 40)
    assert swarm_sizes("10") == 10
    for bad in ("x", "0-4", "9-3", [0, 5], [], True, 2.5):
        with pytest.raises(ValueError, match="n_agents"):
            swarm_sizes(bad)


def test_one_size_keeps_its_run_key_and_several_round_trip_through_json():
    assert TrainConfig(n_agents=[10]).n_agents == 10
    assert run_key(TrainConfig(n_agents=[10])) == run_key(TrainConfig())
    mixed = TrainConfig(n_agents="5-40")
    assert mixed.n_agents == (5, 10, 20, 40)
    assert mixed.to_dict()["n_agents"] == [5, 10, 20, 40]
    assert TrainConfig.from_dict(mixed.to_dict()) == mixed
    assert run_key(mixed) != run_key(TrainConfig())
    assert run_key(TrainConfig(n_agents=[40, 20, 10, 5])) == run_key(mixed)


def test_every_round_shares_its_arenas_out_over_the_sizes():
    assert MIXED.arena_groups() == [(5, 2), (20, 1)]  # the smaller size takes the extra arena
    assert TrainConfig(n_agents="5-40").arena_groups() == [(5, 4), (10, 4), (20, 4), (40, 4)]
    seeds = [env.seed for env in MIXED.with_overrides(seed=3).env_configs()]
    assert seeds == [3, 10_003]
    assert TrainConfig().env_configs() == [TrainConfig().env_config()]


def test_one_policy_learns_from_every_robot_of_every_size():
    trainer = Trainer(MIXED)
    rollouts = trainer.collect()
    assert [r.histories.shape[:3] for r in rollouts] == [(20, 4, 5), (20, 2, 20)]  # 2 rounds
    pairs = trainer._side_by_side([r.histories[:, :, :, -1] for r in rollouts])
    assert pairs.shape == (20, 4 * 5 + 2 * 20, trainer.env.pair_dim)
    # the 20-robot arenas' windows follow the 5-robot arenas' in the batch, robot by robot
    np.testing.assert_array_equal(
        pairs[:, 20:].numpy(), rollouts[1].histories[:, :, :, -1].reshape(20, 40, -1)
    )
    metrics = trainer.update(rollouts)
    assert metrics["step_accepted"] == 1.0
    metrics = trainer.iterate()
    assert {"return_mean_n5", "return_mean_n20"} <= set(metrics)
    assert metrics["env_steps"] == 2 * 6 * 20
    lows, highs = (
        min(metrics["return_mean_n5"], metrics["return_mean_n20"]),
        max(metrics["return_mean_n5"], metrics["return_mean_n20"]),
    )
    assert lows <= metrics["return_mean"] <= highs


def test_a_size_that_cannot_be_trained_together_is_refused_before_training():
    with pytest.raises(ValueError, match="critic central reads the arena's state"):
        MIXED.with_overrides(critic="central")
    with pytest.raises(ValueError, match=r"n_envs \(2\) must be at least the number of swarm"):
        TrainConfig(n_agents="5-40", n_envs=2, episodes_per_iter=2)
    with pytest.raises(ValueError, match="name one"):
        MIXED.env_config()


@pytest.mark.parametrize("protocol", list(available_protocols()))
def test_every_protocol_observes_the_same_shape_at_every_size(protocol):
    """What lets one policy act in swarms of any size: a robot's window does not grow."""
    points = get_protocol(protocol).points
    task = next(name for name, t in available_tasks().items() if t.n_points == points)
    config = TrainConfig(task=task, protocol=protocol, radius=0.24, n_envs=1)
    shapes = {SwarmEnv(config.env_config(n_agents=n)).observation_shape for n in (2, 5, 40, 100)}
    assert len(shapes) == 1


def test_platform_train_takes_a_range_of_sizes(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    args = ["train", "--budget", "smoke", "--agents", "5-10", "--protocol", "set"]
    assert main([*args, "--network", "me-nn"]) == 0
    run_id = capsys.readouterr().out.strip().splitlines()[-1]
    run = client_for(tmp_path).get_run(run_id)
    assert run.info.status == "FINISHED"
    assert run.data.params["n_agents"] == "[5, 10]"
    assert {"return_mean_n5", "return_mean_n10"} <= set(run.data.metrics)
    with pytest.raises(SystemExit, match="2"):  # a usage error
        main(["train", "--budget", "smoke", "--agents", "0-4"])
    assert "n_agents: a range runs from a size >= 1 up" in capsys.readouterr().err
