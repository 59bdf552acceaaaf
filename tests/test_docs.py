"""The documentation's generated and example parts: the CLI reference covers every command and
flag, the tutorials' example files work as shown, and the README's links lead somewhere."""

import re
from pathlib import Path

import pytest

from swarmcomm.cli import build_parser, main
from swarmcomm.cli.reference import commands, markdown

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "tutorials" / "examples"


def test_the_cli_reference_documents_every_command_and_every_flag():
    parser = build_parser()
    text = markdown(parser)
    sections = dict(re.findall(r"^## `platform (\S+)`\n(.*?)(?=^## |\Z)", text, re.M | re.S))
    assert list(sections) == list(commands(parser))
    for name, sub in commands(parser).items():
        for action in sub._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help"):
                    assert f"`{option}`" in sections[name], f"platform {name} {option}"
            if not action.option_strings:
                assert f"`{action.metavar or action.dest}`" in sections[name]


def test_the_cli_reference_gives_defaults_and_meanings():
    sweep = markdown().split("## `platform sweep`")[1].split("## ")[0]
    assert "| `--retries` `RETRIES` | `2` | reruns of a failed cell |" in sweep
    demo = markdown().split("## `platform demo`")[1].split("## ")[0]
    assert "| `--seed` `SEED` | `0` |" in demo


@pytest.mark.parametrize(("name", "cells"), [("spread.toml", 4), ("arms.toml", 24)])
def test_the_sweep_tutorials_example_files_list_their_cells(name, cells, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))
    assert main(["sweep", str(EXAMPLES / name), "--dry-run"]) == 0
    assert f"{cells} cells, {cells} unique trainings" in capsys.readouterr().out


def test_the_readmes_links_lead_to_files_of_the_repository():
    links = re.findall(r"\]\(([^)#\s]+)", (ROOT / "README.md").read_text())
    local = [link for link in links if "://" not in link]
    assert local, "the README links into the documentation"
    missing = [link for link in local if not (ROOT / link).exists()]
    assert not missing


def test_the_readme_is_a_front_page():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_the_tutorials_show_the_files_the_tests_run():
    """Each tutorial includes its example by a snippet line (``--8<-- "path"``), so the page
    shows the very file the tests run; a snippet line mangled (by a formatter, say) would
    show as text instead."""
    snippets = set()
    for page in (ROOT / "docs" / "tutorials").glob("*.md"):
        for line in page.read_text().splitlines():
            if "8<" in line and "[start:" not in line and "[end:" not in line:
                match = re.fullmatch(r'--8<-- "([^":]+)(:\w+)?"', line)
                assert match, f"{page.name}: {line!r} is not a snippet line"
                assert (ROOT / match.group(1)).is_file(), match.group(1)
                snippets.add(match.group(1))
    plugin = "tests/plugins/swarmcomm-gather/swarmcomm_gather/"
    examples = "docs/tutorials/examples/"
    assert snippets >= {
        f"{plugin}gather.py",
        f"{plugin}nearest.py",
        f"{plugin}window_mlp.py",
        f"{examples}spread.toml",
        f"{examples}spread_task.py",
        f"{examples}arms.toml",
        f"{examples}other_paper.py",
    }
