"""Command line and JSON output shared by the studies (not part of the package).

Every study runs as ``python studies/<name>.py --out DIR [--quick]``; the script's folder is
then on ``sys.path``, so ``from _common import ...`` works (pytest adds it too, see
``pythonpath`` in pyproject.toml). Studies that loop over seeds also take ``--workers N``
(a local Dask cluster of N worker processes) or ``--scheduler ADDRESS`` (a running Dask
scheduler); they need ``pip install 'bayesdsm[distributed]'``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path


def study_args(
    doc: str | None,
    argv: list[str] | None,
    *,
    quick_help: str | None = None,
    seed: int | None = None,
    parallel: bool = False,
) -> argparse.Namespace:
    """Parse ``--out DIR`` (created) and ``--quick`` (and ``--seed`` when ``seed`` is given).

    With ``parallel``, also ``--workers N`` and ``--scheduler ADDRESS`` (see :func:`cluster`).
    """
    ap = argparse.ArgumentParser(description=(doc or "").strip().splitlines()[0] if doc else None)
    ap.add_argument("--out", type=Path, required=True, help="output folder (created)")
    ap.add_argument("--quick", action="store_true", help=quick_help or "a short run (<= 60 s)")
    if seed is not None:
        ap.add_argument("--seed", type=int, default=seed)
    if parallel:
        where = ap.add_mutually_exclusive_group()
        where.add_argument(
            "--workers", type=int, default=None, help="run on a local Dask cluster of N processes"
        )
        where.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    args = ap.parse_args(argv)
    if getattr(args, "workers", None) is not None and args.workers < 1:
        ap.error(f"--workers must be >= 1; received {args.workers}")
    args.out.mkdir(parents=True, exist_ok=True)
    return args


@contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None) -> Iterator[object]:
    """Yield ``None`` (serial), or a ``dask.distributed.Client`` closed on exit.

    ``scheduler``: connect to that address; ``workers``: start a local cluster of that
    many single-threaded worker processes (:func:`bayesdsm.batch.local_cluster`).
    """
    if scheduler is None and workers is None:
        yield None
        return
    import cloudpickle
    from distributed import Client

    from bayesdsm.batch import local_cluster

    # the task wrapper below travels by value: remote workers need not import _common
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    with local_cluster(workers) as client:
        yield client


def parallel_map(fn: Callable, arg_tuples: Iterable[tuple], client: object = None) -> list:
    """``[fn(*args) for args in arg_tuples]``, on ``client`` (a Dask client) when given.

    Every call runs with one BLAS thread, serially too, so the numbers do not depend on
    where they ran; ``fn`` must pickle (a module-level function: Dask's cloudpickle
    sends functions of a script's ``__main__`` by value).
    """
    tasks = [tuple(a) for a in arg_tuples]
    if client is None:
        return [_one_blas_thread(fn, *a) for a in tasks]
    futures = [client.submit(_one_blas_thread, fn, *a, pure=False) for a in tasks]
    return client.gather(futures)


def _one_blas_thread(fn: Callable, *args: object) -> object:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1, user_api="blas"):
        return fn(*args)


def write_json(path: Path, data: object, *, indent: int = 2) -> Path:
    """Write ``data`` as JSON to ``path``; return the path."""
    path.write_text(json.dumps(data, indent=indent))
    return path
