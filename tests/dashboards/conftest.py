import pytest

from helpers import store_with


@pytest.fixture(scope="session")
def three_seed_store(tmp_path_factory):
    """A store holding ``platform sweep smoke --seeds 3 --budget smoke`` and nothing else."""
    return store_with(tmp_path_factory, "store3", seeds=3, budget_name="smoke")
