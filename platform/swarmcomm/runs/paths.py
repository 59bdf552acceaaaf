"""Where local results live."""

import os
from pathlib import Path


def results_dir() -> Path:
    """The local results store: ``$SWARMCOMM_RESULTS`` or ``./results``."""
    return Path(os.environ.get("SWARMCOMM_RESULTS", "results"))


def reference_dir() -> Path:
    """The committed archive of the runs behind REPRODUCTION.md: ``$SWARMCOMM_REFERENCE``,
    else ``./results/reference``, else the repository's ``results/reference``."""
    if "SWARMCOMM_REFERENCE" in os.environ:
        return Path(os.environ["SWARMCOMM_REFERENCE"])
    local = Path("results") / "reference"
    if local.is_dir():
        return local
    return Path(__file__).resolve().parents[3] / "results" / "reference"
