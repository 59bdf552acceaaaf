"""The network registry: networks by name, each with its own options declared once and
checked wherever a run is configured (a config, a flag, an experiment file)."""

import pytest
import torch
from torch import nn

from swarmcomm.cli import main
from swarmcomm.learn import HistoryPolicy, TrainConfig
from swarmcomm.learn.models import NETWORKS, NetworkOption, NetworkShape, register_network
from swarmcomm.learn.models.registry import build_network
from swarmcomm.runs.registry import run_key
from swarmcomm.runs.tracking import load_checkpoint, open_store


class Pooled(nn.Module):
    """The window's pairs averaged, then an MLP: a network with options of its own."""

    def __init__(self, shape: NetworkShape, hidden: int, scale: float) -> None:
        super().__init__()
        self.scale = scale
        self.layers = nn.Sequential(
            nn.Linear(shape.pair_dim, hidden), nn.GELU(), nn.Linear(hidden, shape.out_dim)
        )

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        return self.layers(self.scale * windows.mean(-2))


@pytest.fixture
def pooled():
    """The network ``pooled`` (options ``hidden``, ``scale``) registered for one test."""

    @register_network(
        "pooled",
        "the window's mean through an MLP",
        options=(
            NetworkOption("hidden", 32, "hidden units"),
            NetworkOption("scale", 1.0, "input scale"),
        ),
    )
    def build(shape: NetworkShape, hidden: int, scale: float) -> nn.Module:
        return Pooled(shape, hidden, scale)

    yield "pooled"
    NETWORKS.unregister("pooled")


def test_a_networks_options_take_their_defaults_and_the_values_given(pooled):
    policy = HistoryPolicy(2, 43, network=pooled)
    assert policy.net.layers[0].out_features == 32 and policy.net.scale == 1.0
    policy = HistoryPolicy(2, 43, network=pooled, network_options={"hidden": 8, "scale": 2})
    assert policy.net.layers[0].out_features == 8 and policy.net.scale == 2.0
    assert policy.mean_action(torch.zeros(5, 2, 43)).shape == (5, 2)


def test_a_config_checks_a_networks_options_by_their_declaration(pooled):
    TrainConfig(network=pooled, network_options={"hidden": 8})
    with pytest.raises(ValueError, match=r"network 'pooled' has no option\(s\) \['width'\]"):
        TrainConfig(network=pooled, network_options={"width": 8})
    with pytest.raises(ValueError, match="network_options.hidden .* must be a int"):
        TrainConfig(network=pooled, network_options={"hidden": "eight"})
    with pytest.raises(ValueError, match="its options: none"):
        TrainConfig(network_options={"hidden": 8})  # the paper's network has none
    with pytest.raises(ValueError, match="unknown network 'nope'; allowed: history"):
        TrainConfig(network="nope")


def test_options_make_a_cell_of_their_own_and_the_defaults_keep_the_old_key(pooled):
    paper = TrainConfig()
    assert run_key(paper) == "10b24dc7618ab3e4"  # the key of the grid's first cell, as before
    assert run_key(paper.with_overrides(network="history", update_backend="auto")) == run_key(paper)
    plain = TrainConfig(network=pooled)
    wide = TrainConfig(network=pooled, network_options={"hidden": 64})
    assert len({run_key(paper), run_key(plain), run_key(wide)}) == 3


def test_train_takes_a_networks_options_as_flags(pooled, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    args = ["train", "--budget", "smoke", "--network", pooled]
    assert main([*args, "--network-options", "hidden=4", "scale=0.5"]) == 0
    out = capsys.readouterr().out
    assert "update backend: autograd" in out
    state = load_checkpoint(open_store(), out.strip().splitlines()[-1])
    assert state["config"]["network_options"] == {"hidden": 4, "scale": 0.5}
    assert state["policy"]["net.layers.0.weight"].shape == (4, 43)
    assert main([*args, "--network-options", "width=4"]) == 2
    assert "has no option(s) ['width']" in capsys.readouterr().err


def test_list_shows_each_networks_options(pooled, capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "option hidden: hidden units (default 32)" in out


def test_the_concatenated_network_grows_with_the_history_squared_where_sharing_does_not():
    """history-concat: the paper's widths on the concatenated window, no weight sharing."""
    d = 43

    def weights(network: str, h: int) -> int:
        net = build_network(network, NetworkShape(h, d, 2))
        return sum(p.numel() for p in net.parameters())

    for h in (2, 4, 8):
        concat = (h * d + 1) * h * 128 + (h * 128 + 1) * h * 16 + (h * 16 + 1) * 64 + 65 * 2
        shared = (d + 1) * 128 + 129 * 16 + (h * 16 + 1) * 64 + 65 * 2
        assert weights("history-concat", h) == concat
        assert weights("history", h) == shared
        net = build_network("history-concat", NetworkShape(h, d, 2))
        assert net(torch.zeros(5, 3, h, d)).shape == (5, 3, 2)
