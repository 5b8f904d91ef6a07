"""``bayesdsm.batch.local_cluster``: the one local Dask cluster builder, used by the studies."""

from contextlib import contextmanager

import pytest

from bayesdsm import _executor, batch


def test_local_cluster_is_public_and_the_studies_use_it(monkeypatch):
    pytest.importorskip("distributed")
    import _common  # studies/_common.py (on sys.path through pyproject's pythonpath)

    assert batch.local_cluster is _executor.local_cluster
    assert "local_cluster" in batch.__all__
    calls = []

    @contextmanager
    def fake(n_workers):
        calls.append(n_workers)
        yield "client"

    monkeypatch.setattr(batch, "local_cluster", fake)
    with _common.cluster(workers=3) as client:
        assert client == "client"
    assert calls == [3]
    with _common.cluster() as client:
        assert client is None
