import sys

import pytest

from helpers import store_with


@pytest.fixture(scope="session")
def three_seed_store(tmp_path_factory):
    """A store holding ``platform sweep smoke --seeds 3 --budget smoke`` and nothing else."""
    return store_with(tmp_path_factory, "store3", seeds=3, budget_name="smoke")


@pytest.fixture(autouse=True)
def main_module_restored():
    """Put back the test process's ``__main__`` after each dashboard test.

    Streamlit's `AppTest` runs the app as ``sys.modules["__main__"]`` and leaves it there. A
    later test's process pool (started by spawn) then imports that ``__main__`` in every worker:
    each worker ran the whole dashboard, which opened the default store and so left an empty
    ``results/mlflow.db`` in the checkout.
    """
    main = sys.modules["__main__"]
    yield
    sys.modules["__main__"] = main
