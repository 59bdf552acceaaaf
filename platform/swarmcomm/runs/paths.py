"""Where local results live."""

import os
from pathlib import Path


def results_dir() -> Path:
    """The local results store: ``$SWARMCOMM_RESULTS`` or ``./results``."""
    return Path(os.environ.get("SWARMCOMM_RESULTS", "results"))
