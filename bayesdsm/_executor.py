"""Independent tasks on an executor: serial, ``concurrent.futures`` or ``dask.distributed``.

Dask is never imported here: a ``distributed.Client`` is recognised by its class (any
class of its MRO named ``Client`` from a ``distributed`` module) and used through
``client.get_executor(pure=False)``, a ``concurrent.futures.Executor``.

Every task runs with one BLAS thread (``threadpoolctl``), whichever process runs it, so
that its bits do not depend on the BLAS threading of that process: the caller's process
is limited for the whole run (serial and thread-pool tasks), and a task sent to any
other executor limits the process it lands in while it runs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ThreadPoolExecutor, as_completed
from contextlib import contextmanager

from threadpoolctl import threadpool_limits

__all__ = ["as_executor", "run_tasks", "local_cluster"]


def _is_dask_client(obj: object) -> bool:
    return any(
        c.__name__ == "Client" and (c.__module__ or "").split(".")[0] == "distributed"
        for c in type(obj).__mro__
    ) and callable(getattr(obj, "get_executor", None))


def as_executor(executor: object, name: str = "executor") -> Executor | None:
    """Return ``None`` (serial), the ``Executor`` given, or a Dask client's executor.

    Raises
    ------
    TypeError
        For anything else.
    """
    if executor is None or isinstance(executor, Executor):
        return executor
    if _is_dask_client(executor):
        return executor.get_executor(pure=False)
    raise TypeError(
        f"{name} must be None, a concurrent.futures.Executor or a dask.distributed.Client; "
        f"received {type(executor).__name__}"
    )


@contextmanager
def local_cluster(n_workers: int) -> Iterator[object]:
    """A ``dask.distributed.Client`` of a new ``LocalCluster``, closed on exit.

    ``n_workers`` single-threaded worker processes, the scheduler's HTTP server on a free
    port (``dashboard_address=None`` still binds the default 8787, and fails when another
    cluster holds it), and without the
    ``MALLOC_TRIM_THRESHOLD_=65536`` that Dask sets in its workers by default: it turns
    off glibc's dynamic mmap threshold, so every large NumPy temporary is mapped and
    faulted in afresh, which cost identify 1.6× the CPU time here.
    """
    import dask
    from distributed import Client, LocalCluster

    key = "distributed.nanny.pre-spawn-environ"
    env = {k: x for k, x in dask.config.get(key, {}).items() if k != "MALLOC_TRIM_THRESHOLD_"}
    with (
        dask.config.set({key: env}),
        LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def one_blas_thread(fn: Callable, *args: object) -> object:
    """``fn(*args)`` with one BLAS thread in this process (restored afterwards)."""
    with threadpool_limits(1, user_api="blas"):
        return fn(*args)


def run_tasks(
    fn: Callable,
    tasks: Sequence[tuple],
    executor: Executor | None,
    *,
    progress: bool = False,
    desc: str | None = None,
    on_error: Callable[[int, BaseException], object] | None = None,
    sink: Callable[[int, object], None] | None = None,
) -> list:
    """``[fn(*task) for task in tasks]``, in input order, on ``executor``.

    ``fn`` and the tasks must pickle for a process or Dask executor. An exception of a
    task (or of its transport) is passed to ``on_error(index, exc)``, whose return value
    takes the task's place; without ``on_error`` the remaining tasks are cancelled and
    the exception is raised. With ``sink``, each result is passed to ``sink(index,
    result)`` as it arrives instead of being kept (the list returned holds ``None``).
    ``progress`` shows a tqdm bar of completed tasks.
    """
    from tqdm.auto import tqdm

    out: list = [None] * len(tasks)

    def keep(i: int, value: object) -> None:
        if sink is None:
            out[i] = value
        else:
            sink(i, value)

    with (
        threadpool_limits(1, user_api="blas"),
        tqdm(total=len(tasks), desc=desc, unit="task", disable=not progress) as bar,
    ):
        if executor is None:
            for i, task in enumerate(tasks):
                keep(i, _result(lambda t=task: fn(*t), i, on_error))
                bar.update()
            return out
        if isinstance(executor, ThreadPoolExecutor):  # this process: already limited
            futures = {executor.submit(fn, *task): i for i, task in enumerate(tasks)}
        else:
            futures = {executor.submit(one_blas_thread, fn, *t): i for i, t in enumerate(tasks)}
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                keep(i, _result(fut.result, i, on_error))
                bar.update()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return out


def _result(get: Callable[[], object], index: int, on_error) -> object:
    if on_error is None:
        return get()
    try:
        return get()
    except Exception as exc:  # noqa: BLE001 - a failed task becomes a value, by request
        return on_error(index, exc)
