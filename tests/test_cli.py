import subprocess
import sys

import pytest
from PIL import Image

from swarmcomm.cli import main


def test_demo_writes_a_gif(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path))
    assert main(["demo", "--task", "link", "--protocol", "2dsp", "--steps", "20"]) == 0
    path = capsys.readouterr().out.strip().splitlines()[-1]
    assert path.startswith(str(tmp_path)) and path.endswith(".gif")
    with Image.open(path) as gif:
        assert gif.n_frames == 5


def test_bad_arguments_exit_2_without_traceback():
    for args in (
        ["demo", "--task", "chain"],
        ["demo", "--steps", "0"],
        ["demo", "--task", "edge", "--protocol", "2dsp"],
    ):
        out = subprocess.run(
            [sys.executable, "-m", "swarmcomm.cli", *args], capture_output=True, text=True
        )
        assert out.returncode == 2, args
        assert "Traceback" not in out.stderr
        assert "error" in out.stderr


def test_list_shows_tasks_and_protocols(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("edge", "link", "sensor", "1d", "2d", "2dsp"):
        assert name in out


def test_every_train_config_field_is_a_documented_train_flag(tmp_path, monkeypatch, capsys):
    """A field added to TrainConfig is a ``platform train`` flag, typed and described by the
    field itself; a flag given sets the field of the run it starts."""
    import dataclasses

    from swarmcomm.learn import TrainConfig
    from swarmcomm.learn.config import field_docs
    from swarmcomm.runs.tracking import open_store

    docs = field_docs(TrainConfig)
    assert set(docs) == {f.name for f in dataclasses.fields(TrainConfig)}
    assert all(len(doc) > 5 for doc in docs.values())
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    usage = " ".join(capsys.readouterr().out.split())
    for field in dataclasses.fields(TrainConfig):
        assert "--" + field.name.replace("_", "-") in usage
        assert " ".join(docs[field.name].split()) in usage

    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    flags = ["--max-kl", "0.02", "--no-normalize-advantages", "--critic", "central"]
    assert main(["train", "--budget", "smoke", "--seed", "4", "--value-epochs", "2", *flags]) == 0
    run_id = capsys.readouterr().out.strip().splitlines()[-1]
    params = open_store().get_run(run_id).data.params
    assert (params["max_kl"], params["normalize_advantages"], params["critic"]) == (
        "0.02",
        "False",
        "central",
    )
    assert (params["value_epochs"], params["seed"], params["iterations"]) == ("2", "4", "2")


def test_counts_below_one_are_refused_with_the_flag_named():
    for args, flag in (
        (["train", "--history", "0"], "--history"),
        (["sweep", "smoke", "--seeds", "0"], "--seeds"),
        (["sweep", "smoke", "--retries", "-1"], "--retries"),
        (["evaluate", "--episodes", "0"], "--episodes"),
    ):
        out = subprocess.run(
            [sys.executable, "-m", "swarmcomm.cli", *args], capture_output=True, text=True
        )
        assert out.returncode == 2, args
        assert f"error: argument {flag}: must be >= " in out.stderr, out.stderr


def test_output_cut_short_by_its_reader_ends_without_a_traceback():
    """``platform list | head -1``: the reader has gone before the listing is written."""
    listing = subprocess.Popen(
        [sys.executable, "-m", "swarmcomm.cli", "list"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    listing.stdout.close()  # every write of the listing then meets a closed pipe
    errors = listing.stderr.read()
    assert listing.wait(timeout=120) == 141, errors
    assert "Traceback" not in errors and "BrokenPipe" not in errors, errors
