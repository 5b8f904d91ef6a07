import numpy as np
import pytest
from _common import cluster, parallel_map  # the studies' Dask helpers (pythonpath: studies)


def pytest_addoption(parser):
    group = parser.getgroup("bayesdsm")
    group.addoption(
        "--workers", type=int, default=None, help="run the calibration datasets on N local Dask workers"
    )
    group.addoption("--scheduler", default=None, help="run them on the Dask scheduler at ADDRESS")


@pytest.fixture
def rng():
    """Seeded generator: every statistical test is reproducible."""
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def pmap(request):
    """``pmap(fn, arg_tuples)``: serial, or on Dask with ``--workers N`` / ``--scheduler``.

    One BLAS thread per call either way, so the numbers are the same; ``fn`` must be a
    module-level function of a test module.
    """
    workers = request.config.getoption("--workers")
    scheduler = request.config.getoption("--scheduler")
    with cluster(workers, scheduler) as client:
        yield lambda fn, arg_tuples: parallel_map(fn, arg_tuples, client)
