"""REPRODUCTION.md's Setup table against the code's defaults: the report's choices and
departures must say what the code does."""

import re
import tomllib
from pathlib import Path

import torch

from swarmcomm.analysis.report import PLATEAU_SHARE
from swarmcomm.learn import BUDGETS, HistoryPolicy, TrainConfig
from swarmcomm.protocols.scene_features import encode_path_length
from swarmcomm.sim.robot import RobotSpec
from swarmcomm.tasks.link import MIN_SEPARATION

ROOT = Path(__file__).resolve().parent.parent


def setup_table() -> dict[str, str]:
    """Item -> the "here" column of the report's "Choices and departures" table."""
    text = (ROOT / "REPRODUCTION.md").read_text()
    section = text.split("### Choices and departures", 1)[1].split("\n### ", 1)[0]
    rows = [line.split(" | ") for line in section.splitlines() if line.startswith("| ")]
    return {row[0].strip("| "): row[1] for row in rows[1:]}


def number(value: float) -> str:
    return f"{value:g}"


def test_the_setup_table_says_what_the_code_does():
    table, config, robot = setup_table(), TrainConfig(), RobotSpec()
    assert (
        f"{number(config.arena_size)} m x {number(config.arena_size)} m" in table["arena, robots"]
    )
    assert f"{config.n_agents} robots" in table["arena, robots"]
    assert f"radius {number(robot.radius)} m" in table["robot"]
    assert f"top speed {number(robot.top_speed)} m/s" in table["robot"]
    assert f"{config.substeps} substeps" in table["physics"]
    assert f"{config.episode_steps} control steps" in table["episode"]
    short = ", ".join(f"{a:g}°" for a in robot.short_beam_angles_deg)
    assert f"{len(robot.short_beam_angles_deg)} short beams ({short}; " in table["IR sensors"]
    assert f"{number(robot.short_beam_range)} m)" in table["IR sensors"]
    assert f"{len(robot.long_beam_angles_deg)} long beams" in table["IR sensors"]
    assert f"{number(robot.long_beam_range)} m)" in table["IR sensors"]
    radii = table["communication radius"]
    assert radii.startswith(f"{number(config.radius)} m for the edge task")
    for name, radius in (("link-obs", 0.24), ("link-obs-r020", 0.2)):
        spec = tomllib.loads((ROOT / "experiments" / f"{name}.toml").read_text())
        assert spec["overrides"]["radius"] == radius and f"{number(radius)} m" in radii
    bins = f"{config.n_distance} distance bins over [0, r] x {config.n_bearing} bearing bins"
    assert bins in table["histograms"]
    assert encode_path_length(0.3, 0.2) == 1 / (1 + 0.3 / 0.2)
    assert f"more than {number(MIN_SEPARATION)} m apart" in table["link points"]
    widths = f"{config.pair_hidden} and {config.pair_embedding} units"
    assert widths in table["policy"] and f"{config.head_hidden} units" in table["policy"]
    assert f"log-std {number(config.init_log_std)}" in table["initial policy"]
    trpo = table["TRPO"]
    assert f"max KL {number(config.max_kl)}, {config.cg_iters} conjugate-gradient" in trpo
    assert f"damping {number(config.cg_damping)}" in trpo
    assert f"{config.line_search_steps} halvings" in trpo and config.line_search_backtrack == 0.5
    assert f"{config.fvp_subsample:.0%}".replace("%", " %") in trpo
    steps = config.episodes_per_iter * config.episode_steps
    assert f"{config.episodes_per_iter} episodes of {config.episode_steps} steps" in table["batch"]
    assert f"{steps:,} environment steps" in table["batch"]
    assert (
        f"gamma {number(config.gamma)} and lambda {number(config.gae_lambda)}"
        in (table["advantages"])
        and config.normalize_advantages
    )
    value = table["value baseline"]
    assert f"{config.value_epochs} epochs, minibatches of {config.value_minibatch:,}" in value
    assert f"rate {number(config.value_lr)}" in value and config.critic == "local"
    for name, iterations in (("5M", 625), ("10M", 1250)):
        assert BUDGETS[name]["iterations"] == iterations
        assert (
            f"{name} ({iterations:,}" in table["budget"]
            or f"{name} ({iterations}" in (table["budget"])
        )


def test_the_plateau_threshold_the_report_states_is_the_one_its_tables_apply():
    statistics = (ROOT / "REPRODUCTION.md").read_text().split("### Statistics", 1)[1]
    assert f"gain is under {PLATEAU_SHARE:.0%}".replace("%", " %") in statistics


def test_the_initial_policy_is_as_the_table_says():
    """A fresh output layer is uniform in +-1/sqrt(64); scaled by 0.01 it spans +-0.00125."""
    torch.manual_seed(0)
    weight = HistoryPolicy(2, 43).net.head[-1].weight.abs()
    bound = 0.01 / 64**0.5
    assert weight.max() <= bound and weight.max() > 0.8 * bound
    assert "output layer scaled by 0.01" in setup_table()["initial policy"]


def test_the_report_quotes_only_files_that_exist():
    """Every relative link of the report and its appendices names a file of the repository."""
    for path in [ROOT / "REPRODUCTION.md", *(ROOT / "docs").rglob("*.md")]:
        for target in re.findall(r"\]\(([^)#]+)\)", path.read_text()):
            if "://" in target:
                continue
            assert (path.parent / target).exists(), f"{path.name} links {target}"
