"""The image's pinned dependencies (container/requirements.txt) against the package's ranges:
a dependency added to pyproject.toml, or a range moved past its pin, needs `bash container/lock`."""

import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]


def pinned() -> dict[str, str]:
    lines = (ROOT / "container" / "requirements.txt").read_text().splitlines()
    pins = {}
    for line in lines:
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            pins[canonicalize_name(name)] = version
    return pins


def test_the_image_pins_every_dependency_within_its_range():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = [*project["dependencies"], *project["optional-dependencies"]["cluster"]]
    pins = pinned()
    for text in wanted:
        requirement = Requirement(text)
        name = canonicalize_name(requirement.name)
        assert name in pins, f"{name} is not in container/requirements.txt: run bash container/lock"
        assert requirement.specifier.contains(pins[name], prereleases=True), (
            f"{name}=={pins[name]} is outside {requirement.specifier}: run bash container/lock"
        )


def test_the_dockerfile_installs_the_pins_before_the_source():
    """The layer order that keeps a rebuild after a source edit in seconds."""
    lines = (ROOT / "Dockerfile").read_text().replace("\\\n", " ").splitlines()
    steps = [line for line in lines if line.startswith(("COPY", "RUN"))]
    install = next(
        i for i, s in enumerate(steps) if "container/requirements.txt" in s and "RUN" in s
    )
    source = next(i for i, s in enumerate(steps) if s.startswith("COPY platform"))
    assert install < source
    assert any(line.startswith("EXPOSE 5000 8501") for line in lines)
