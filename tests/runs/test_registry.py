import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from swarmcomm.learn import BUDGETS, TrainConfig, budget
from swarmcomm.runs.registry import (
    ExperimentError,
    list_sweeps,
    load_sweep,
    run_key,
    unique_cells,
)


def test_the_named_sweeps_exist():
    assert {"edge-history", "edge-obs", "link-obs", "paper", "smoke"} <= set(list_sweeps())


def test_paper_sweep_expansion():
    counts = {
        name: len(load_sweep(name).cells) for name in ("edge-history", "edge-obs", "link-obs")
    }
    assert counts == {"edge-history": 3 * 8, "edge-obs": 5 * 8, "link-obs": 4 * 8}
    paper = load_sweep("paper")
    assert len(paper.cells) == 96
    assert len(unique_cells(paper)) == 88
    assert paper.parts == ("edge-history", "edge-obs", "link-obs")
    assert load_sweep("edge-history").variants() == ["h2", "h4", "h8"]
    assert load_sweep("edge-obs").variants() == ["2d", "1d", "d", "b", "sensor"]
    assert load_sweep("link-obs").variants() == ["sensor", "1d", "2d", "2dsp"]
    assert "link-obs/2dsp" in paper.variants()


def test_cells_shared_by_two_sweeps_have_the_same_key():
    history = {(c.variant, c.seed): c.key for c in load_sweep("edge-history").cells}
    obs = {(c.variant, c.seed): c.key for c in load_sweep("edge-obs").cells}
    for seed in range(8):
        assert history[("h2", seed)] == obs[("2d", seed)]
    assert history[("h4", 0)] not in obs.values()
    for name in ("edge-history", "edge-obs", "link-obs"):
        keys = [c.key for c in load_sweep(name).cells]
        assert len(set(keys)) == len(keys)


def test_overrides_of_seeds_and_budget_change_the_cells():
    smoke = load_sweep("edge-history", seeds=2, budget_name="smoke")
    assert len(smoke.cells) == 6
    assert all(c.config.iterations == 2 for c in smoke.cells)
    assert smoke.cells[0].key != load_sweep("edge-history").cells[0].key


def test_arms_are_named_variants_with_their_own_settings():
    sweep = load_sweep("link-ablations")
    variants = sweep.variants()
    assert variants[:3] == ["faithful", "r024", "r022"] and "ep8" in variants
    assert sweep.baseline == "faithful"
    by_variant = {c.variant: c.config for c in sweep.cells if c.seed == 0}
    faithful = by_variant["faithful"]
    assert (faithful.task, faithful.protocol, faithful.critic) == ("link", "2dsp", "local")
    assert by_variant["central"].critic == "central"
    assert by_variant["combined"].protocol == "2dsp-count"
    assert by_variant["ep8"].iterations == 2 * faithful.iterations
    # Equal experience within the comparison.
    steps = {v: c.iterations * c.episodes_per_iter * c.episode_steps for v, c in by_variant.items()}
    assert set(steps.values()) == {150 * 16 * 500}
    assert len(sweep.cells) == 3 * len(variants)


def test_a_file_of_overrides_alone_is_one_variant():
    sweep = load_sweep("link-faithful-long")
    assert sweep.variants() == ["default"] and len(sweep.cells) == 3
    assert {c.config.iterations for c in sweep.cells} == {1250}


def test_arms_combine_with_grid_axes(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(tmp_path))
    (tmp_path / "mix.toml").write_text(
        'budget = "smoke"\nseeds = 1\n[grid]\nhistory = [2, 4]\n'
        "[arms.plain]\n[arms.wide]\nmax_kl = 0.02\n"
    )
    sweep = load_sweep("mix")
    assert sweep.variants() == ["plain-h2", "plain-h4", "wide-h2", "wide-h4"]
    assert [c.config.max_kl for c in sweep.cells] == [0.01, 0.01, 0.02, 0.02]


def test_swarm_sizes_are_a_grid_axis_whose_single_size_keeps_its_key(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(tmp_path))
    (tmp_path / "sizes.toml").write_text(
        'budget = "smoke"\nseeds = 1\n[grid]\nn_agents = [10, "5-10", [5, 40]]\n'
    )
    sweep = load_sweep("sizes")
    assert sweep.variants() == ["n10", "n5-10", "n5-40"]
    assert [c.config.n_agents for c in sweep.cells] == [10, (5, 10), (5, 40)]
    plain = TrainConfig(**budget("smoke"))
    assert sweep.cells[0].key == run_key(plain)


BAD_FILES = [
    ("[arms.x]\nwheels = 3\n", "arms.x.wheels"),
    ("[arms]\nx = 3\n", "field 'arms'"),
    ('include = ["smoke"]\n[arms.x]\n', "not both"),
    ('baseline = "y"\n[arms.x]\n', "field 'baseline'"),
    ("grid = 3\n", "field 'grid'"),
    ('seeds = 100000000\n[grid]\ntask = ["edge"]\n', "100,000,000 cells"),
    ('colour = "red"\n[grid]\ntask = ["edge"]\n', "unknown field"),
    ('[grid]\ntask = ["edge"]\nwheels = [3]\n', "grid.wheels"),
    ('[grid]\ntask = ["edge"]\nprotocol = ["3d"]\n', "allowed: sensor"),
    ('budget = "huge"\n[grid]\ntask = ["edge"]\n', "field 'budget'"),
    ('seeds = 0\n[grid]\ntask = ["edge"]\n', "field 'seeds'"),
    ('[grid]\ntask = "edge"\n', "grid.task"),
    ('[grid]\ntask = ["edge"]\nhistory = [0]\n', "history"),
    ("[grid\n", "not valid TOML"),
    ('include = ["bad"]\n', "include cycle"),
]


@pytest.mark.parametrize(("text", "message"), BAD_FILES)
def test_bad_experiment_files_name_the_file_and_field(tmp_path, monkeypatch, text, message):
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(tmp_path))
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ExperimentError, match=message) as error:
        load_sweep("bad")
    assert "bad.toml" in str(error.value)


def test_bad_sweep_on_the_command_line_exits_2(tmp_path):
    (tmp_path / "bad.toml").write_text('[grid]\ntask = ["edge"]\nprotocol = ["3d"]\n')
    env = {"SWARMCOMM_EXPERIMENTS": str(tmp_path), "PATH": "/usr/bin:/bin"}
    for args in (
        ["sweep", "bad", "--dry-run"],
        ["sweep", "nope", "--dry-run"],
        ["sweep", "smoke", "--workers", "0"],
        ["status", "smoke", "--tracking-uri", "bogus://x"],
        ["sweep", "smoke", "--tracking-uri", "bogus://x"],
    ):
        out = subprocess.run(
            [sys.executable, "-m", "swarmcomm.cli", *args], capture_output=True, text=True, env=env
        )
        assert out.returncode == 2, (args, out.stderr)
        assert "Traceback" not in out.stderr


def test_the_run_keys_of_every_experiment_file_are_pinned():
    """Every shipped experiment file, at its own budget and at each named one, expands to the
    same cells with the same run keys as when this file was written: a refactoring of the
    registry or of TrainConfig that changed a key would orphan every recorded run. (A new
    experiment file adds its cells to data/run_keys.json.)"""
    pinned = json.loads((Path(__file__).parent / "data" / "run_keys.json").read_text())
    expanded = {
        f"{name} {budget_name or 'file'}": pinned_cells(name, budget_name)
        for name in list_sweeps()
        for budget_name in (None, *BUDGETS)
    }
    assert expanded == pinned


def pinned_cells(name: str, budget_name: str | None) -> list[str]:
    """``PART/VARIANT/SEED KEY`` per cell, or the one line saying why the budget cannot train
    the file (the smoke budget's 2 arenas a round and a grid of 4 swarm sizes)."""
    try:
        cells = load_sweep(name, budget_name=budget_name).cells
    except ExperimentError as error:
        return [f"refused: {str(error).rpartition(': ')[2]}"]
    return [f"{c.sweep}/{c.variant}/{c.seed} {c.key}" for c in cells]


def test_edge_obs_long_continues_the_paper_grids_edge_obs_cells():
    """Each edge-obs-long cell is a grid cell but for its iterations, so a sweep continues the
    grid's finished run instead of training 400 iterations from scratch."""
    grid = {c.key for c in load_sweep("paper", budget_name="paper").cells if c.sweep == "edge-obs"}
    long = load_sweep("edge-obs-long").cells
    assert {c.config.iterations for c in long} == {400}
    assert {run_key(c.config.with_overrides(iterations=200)) for c in long} == grid


def test_a_configs_dict_is_what_asdict_gives_and_a_copy():
    """Run keys hash `TrainConfig.to_dict`: it must hold what `dataclasses.asdict` holds (its
    fast copy aside), and changing it must not change the config."""
    config = TrainConfig(
        n_agents="5-40", protocol="set", network="me-nn", network_options={"hidden": 32}
    )
    values = config.to_dict()
    expected = dataclasses.asdict(config)
    expected["n_agents"] = [5, 10, 20, 40]
    assert values == expected
    assert [type(v) for v in values.values()] == [type(v) for v in expected.values()]
    values["network_options"]["hidden"] = 64
    assert config.network_options == {"hidden": 32}
