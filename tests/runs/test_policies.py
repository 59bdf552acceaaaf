"""Shipped policies: exported from a run, evaluated and watched without the store."""

import json

import torch
from PIL import Image

from swarmcomm.cli import main
from swarmcomm.learn import load_policy
from swarmcomm.runs.policies import load_policy_file
from swarmcomm.runs.tracking import load_checkpoint, open_store


def test_a_run_exported_as_a_policy_file_evaluates_and_renders(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    args = ["train", "--budget", "smoke", "--task", "link", "--protocol", "2dsp", "--seed", "1"]
    assert main(args) == 0
    run_id = capsys.readouterr().out.strip().splitlines()[-1]

    out = tmp_path / "policies" / "link-2dsp.pt"
    assert main(["export-policy", run_id, "--out", str(out)]) == 0
    assert out.stat().st_size < 200_000  # a policy, not the training state
    description = json.loads(out.with_suffix(".json").read_text())
    assert description["run_id"] == run_id and description["iteration"] == 2
    assert description["config"]["protocol"] == "2dsp" and "return_mean" in description["final"]
    assert len(description["git_commit"]) >= 7

    config, policy = load_policy_file(out)
    _, from_store = load_policy(load_checkpoint(open_store(), run_id))
    histories = torch.rand(5, 10, config.history, policy.net.pair_dim)
    torch.testing.assert_close(policy.mean_action(histories), from_store.mean_action(histories))

    capsys.readouterr()
    args = ["evaluate", "--checkpoint", str(out), "--agents", "5,20", "--episodes", "2"]
    assert main(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split() == [
        *("agents", "return_mean", "return_std", "linked", "link_quality"),
        *("success", "spread", "coverage"),  # the task is fulfilled; how spread out; covered
    ]
    assert [line.split()[0] for line in lines[1:]] == ["5", "20"]

    gif = tmp_path / "demo.gif"
    demo = ["demo", "--checkpoint", str(out), "--steps", "10", "--agents", "7", "--out", str(gif)]
    assert main(demo) == 0
    assert "mean actions" in capsys.readouterr().out
    with Image.open(gif) as image:
        assert image.size == (360, 360)


def test_evaluate_needs_exactly_one_source(tmp_path, capsys):
    assert main(["evaluate"]) == 2
    assert main(["evaluate", "RUN", "--controller", "chain"]) == 2
    assert main(["evaluate", "--checkpoint", str(tmp_path / "missing.pt")]) == 2
    assert "no policy file" in capsys.readouterr().err


def test_baseline_controllers_from_the_command_line(capsys):
    args = ["evaluate", "--controller", "chain", "--agents", "10", "--episodes", "2"]
    assert main(args) == 0
    row = capsys.readouterr().out.strip().splitlines()[-1].split()
    assert row[0] == "10" and float(row[3]) > 0.8  # linked most of the time
    assert main(["evaluate", "--controller", "chain", "--task", "edge"]) == 2
