"""Baseline evaluations as runs of the store: recorded once, found again, archived, imported."""

import numpy as np
import pytest

from helpers import client_for
from swarmcomm.learn import TrainConfig
from swarmcomm.learn.evaluate import episode_values
from swarmcomm.learn.play import uniform_random
from swarmcomm.runs.archive import archive_sweeps, import_archive
from swarmcomm.runs.baselines import (
    RANDOM,
    Baseline,
    baseline_episodes,
    baseline_key,
    baseline_run_ids,
    controller_factory,
)

CONFIG = TrainConfig(task="link", protocol="2d", episode_steps=120, radius=0.24)
RANDOM_6 = Baseline(RANDOM, n_agents=6, episodes=4, seed=7)


def test_a_baseline_is_evaluated_once_and_read_back_from_the_store(store):
    client = client_for(store)
    said = []
    first = baseline_episodes(client, CONFIG, RANDOM_6, said.append)
    again = baseline_episodes(client, CONFIG, RANDOM_6, said.append)
    assert len(said) == 1 and "evaluating random commands" in said[0]
    assert len(baseline_run_ids(client)) == 1
    direct = episode_values(lambda env: uniform_random(7), CONFIG, 6, 4, 7)
    assert set(first) == set(direct) == {
        "return", "linked", "link_quality", "success", "spread", "coverage"
    }  # fmt: skip
    for name, values in direct.items():
        assert values.shape == (4,)
        assert np.array_equal(first[name], values) and np.array_equal(again[name], values)


def test_a_baselines_key_is_its_arena_and_evaluation_not_its_protocol_seed():
    key = baseline_key(CONFIG, RANDOM_6)
    assert baseline_key(CONFIG.with_overrides(seed=3, n_envs=2), RANDOM_6) == key
    assert baseline_key(CONFIG.with_overrides(radius=0.2), RANDOM_6) != key
    assert baseline_key(CONFIG, Baseline(RANDOM, 6, 4, seed=8)) != key
    assert baseline_key(CONFIG, Baseline("chain", 6, 4, seed=7)) != key
    with pytest.raises(ValueError, match="unknown controller 'nope'; known: random"):
        controller_factory(Baseline("nope", 6, 4, 7))


def test_the_archive_carries_the_baselines_to_another_store(store, tmp_path):
    client = client_for(store)
    values = baseline_episodes(client, CONFIG, RANDOM_6)
    archive_sweeps(client, [], tmp_path / "archive")  # no sweep: the baselines alone
    other = client_for(tmp_path / "other")
    import_archive(other, tmp_path / "archive")
    said = []
    imported = baseline_episodes(other, CONFIG, RANDOM_6, said.append)
    assert said == []  # read from the imported run, not evaluated again
    assert all(np.array_equal(imported[k], v) for k, v in values.items())
