import os

import numpy as np
import pytest

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
