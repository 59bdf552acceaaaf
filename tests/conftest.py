import os
import sys
from pathlib import Path

# One thread per process: the suite runs two processes on two cores, and each starts more
# (sweep workers, servers). Torch's default of a thread per core oversubscribes them, and an
# operation split over threads then waits on a descheduled one (an index_add of a mean
# embedding took 76 ms instead of 0.2 ms). Set before torch loads; inherited by subprocesses.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from helpers import store_with  # noqa: E402

torch.set_num_threads(1)
os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

CHECKOUT_STORE = Path(__file__).resolve().parent.parent / "results" / "mlflow.db"
"""The checkout's own default store, which no test may create."""
_STORE_BEFORE = pytest.StashKey[bool]()
"""Whether `CHECKOUT_STORE` was there when the run began (a user's own store: not checked)."""


def pytest_sessionstart(session):
    session.config.stash[_STORE_BEFORE] = CHECKOUT_STORE.exists()


def pytest_sessionfinish(session, exitstatus):
    """Fail a run of the tests (in the process that ran them all, not an xdist worker) that
    left a store in the checkout: a test, or a process it started, used the default store."""
    if hasattr(session.config, "workerinput") or session.config.stash[_STORE_BEFORE]:
        return
    if CHECKOUT_STORE.exists():
        writer = session.config.get_terminal_writer()
        writer.line()
        writer.line(f"a test created {CHECKOUT_STORE}: something used the default store", red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(autouse=True)
def main_module_restored():
    """Put back the test process's ``__main__`` after each test.

    Streamlit's `AppTest` (the dashboard's tests, the moved store's) runs the app as
    ``sys.modules["__main__"]`` and leaves it there. A later test's process pool (started by
    spawn) then imports that ``__main__`` in every worker: each worker ran the whole dashboard,
    which opened the default store and so left an empty ``results/mlflow.db`` in the checkout.
    """
    main = sys.modules["__main__"]
    yield
    sys.modules["__main__"] = main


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
