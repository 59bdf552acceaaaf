import subprocess
import sys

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
