import os

import numpy as np
import pytest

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
