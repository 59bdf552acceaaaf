import os
import re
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


def test_list_shows_tasks_protocols_and_networks(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("edge", "link", "sensor", "1d", "2d", "2dsp"):
        assert name in out
    networks = out[out.index("networks:") : out.index("sweeps:")]
    for name in ("history", "history-relu", "history-layernorm"):
        assert f"  {name} " in networks


def test_train_says_which_update_backend_trains_and_records_it(tmp_path, monkeypatch, capsys):
    from swarmcomm.runs.tracking import open_store

    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    for network, used in (("history", "fast"), ("history-layernorm", "autograd")):
        assert main(["train", "--budget", "smoke", "--network", network]) == 0
        out = capsys.readouterr().out
        assert f"update backend: {used}" in out
        params = open_store().get_run(out.strip().splitlines()[-1]).data.params
        assert (params["network"], params["update_backend"]) == (network, "auto")
        assert params["update_backend_used"] == used


def test_fast_on_an_unsupported_network_stops_before_training_in_one_line(tmp_path):
    env = dict(os.environ, SWARMCOMM_RESULTS=str(tmp_path / "results"))
    args = ["train", "--budget", "smoke", "--network", "history-relu", "--update-backend", "fast"]
    out = subprocess.run(
        [sys.executable, "-m", "swarmcomm.cli", *args], capture_output=True, text=True, env=env
    )
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr
    assert "update_backend fast does not support network 'history-relu'" in out.stderr
    assert "ReLU layers" in out.stderr
    assert not (tmp_path / "results").exists()  # no store, no run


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


HEAVY = ("numba", "scipy", "torch", "mlflow")


def _modules_after(*args: str) -> tuple[int, list[str]]:
    """``platform ARGS``'s exit code in a fresh interpreter, and which of `HEAVY` it imported."""
    code = (
        "import sys\nfrom swarmcomm.cli import main\n"
        "try:\n    rc = main(sys.argv[1:])\nexcept SystemExit as exit:\n    rc = exit.code\n"
        f"print(rc, *sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120
    )
    rc, *loaded = out.stdout.splitlines()[-1].split()  # after the help text, if any
    return int(rc), loaded


def test_help_and_a_misspelt_sweep_answer_without_loading_the_simulator():
    """``platform --help`` and ``platform sweep NAME`` with a wrong name read no registry of
    tasks or protocols and no store: they took about 5 s when the parser loaded the simulator
    (numba, scipy) to list the task names, and the sweep command imported MLflow first."""
    assert _modules_after("--help") == (0, [])
    assert _modules_after("sweep", "nope", "--dry-run") == (2, [])
    rc, loaded = _modules_after("demo", "--task", "nope")  # a checked name loads the registry
    assert rc == 2 and "numba" in loaded


def test_a_broken_plugin_is_one_line_when_a_task_name_is_checked(tmp_path):
    """An installed plugin that fails to import is reported when the registry is first read,
    here by checking ``--task``, as one line and exit code 2."""
    dist = tmp_path / "broken_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[swarmcomm.tasks]\nbroken = no_such_module:Task\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    out = subprocess.run(
        [sys.executable, "-m", "swarmcomm.cli", "demo", "--task", "edge"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        "platform: error: plugin 'broken' (swarmcomm.tasks = 'no_such_module:Task') failed to "
        "load: ModuleNotFoundError: No module named 'no_such_module'"
    ]


def test_the_help_lists_every_task_and_protocol_name_whole(capsys, monkeypatch):
    """Where a help text lists the names (``one of: ...``), none is broken at its hyphen
    across two lines (``2dsp-`` / ``nopath``), so each can be read and copied as it is."""
    from swarmcomm.protocols import available_protocols
    from swarmcomm.tasks import available_tasks

    monkeypatch.setenv("COLUMNS", "80")
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    words = set(re.split(r"[\s,;:()]+", capsys.readouterr().out))
    assert {*available_tasks(), *available_protocols()} <= words
