import pytest

from swarmcomm.runs.executors import LocalExecutor
from swarmcomm.runs.registry import load_sweep
from swarmcomm.runs.sweep import run_sweep


def store_with(tmp_path_factory, name: str, **flags):
    """A fresh results store filled by a real smoke sweep (2 workers) run with ``flags``."""
    root = tmp_path_factory.mktemp(name)
    mp = pytest.MonkeyPatch()
    mp.setenv("SWARMCOMM_RESULTS", str(root / "results"))
    executor = LocalExecutor(2)
    try:
        run_sweep(load_sweep("smoke", **flags), executor)
    finally:
        executor.shutdown()
    mp.undo()
    return root


@pytest.fixture(scope="session")
def filled_store(tmp_path_factory):
    """A results store filled by a real smoke sweep (4 cells, 2 workers)."""
    return store_with(tmp_path_factory, "store")


@pytest.fixture(scope="session")
def three_seed_store(tmp_path_factory):
    """A store holding ``platform sweep smoke --seeds 3 --budget smoke`` and nothing else."""
    return store_with(tmp_path_factory, "store3", seeds=3, budget_name="smoke")
