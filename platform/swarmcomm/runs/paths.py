"""Where local results live."""

import os
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[3]


def results_dir() -> Path:
    """The local results store: ``$SWARMCOMM_RESULTS`` or ``./results``."""
    return Path(os.environ.get("SWARMCOMM_RESULTS", "results"))


def _shipped(name: str, variable: str) -> Path:
    """A folder the repository ships under results/: ``$VARIABLE``, else ``./results/NAME``
    (a clone's working directory), else the repository's ``results/NAME``."""
    if variable in os.environ:
        return Path(os.environ[variable])
    local = Path("results") / name
    if local.is_dir():
        return local
    return REPOSITORY / "results" / name


def reference_dir() -> Path:
    """The committed archive of the runs behind REPRODUCTION.md (``$SWARMCOMM_REFERENCE``)."""
    return _shipped("reference", "SWARMCOMM_REFERENCE")


def policies_dir() -> Path:
    """The trained policies this repository ships (``$SWARMCOMM_POLICIES``)."""
    return _shipped("policies", "SWARMCOMM_POLICIES")
