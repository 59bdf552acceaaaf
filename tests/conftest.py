import os

import numpy as np
import pytest

from helpers import store_with

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def store(tmp_path, monkeypatch):
    """An empty results store and experiments folder under ``tmp_path`` (returned)."""
    monkeypatch.setenv("SWARMCOMM_RESULTS", str(tmp_path / "results"))
    monkeypatch.setenv("SWARMCOMM_EXPERIMENTS", str(tmp_path / "experiments"))
    (tmp_path / "experiments").mkdir()
    return tmp_path


@pytest.fixture(scope="session")
def filled_store(tmp_path_factory):
    """A results store filled by a real smoke sweep (4 cells, 2 workers), for the session."""
    return store_with(tmp_path_factory, "store")
