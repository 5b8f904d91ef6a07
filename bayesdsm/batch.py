"""Many independent identifications or criticisms, on one core or on a cluster.

``identify_many`` and ``criticize_many`` run :func:`bayesdsm.identify` or
:func:`bayesdsm.criticize` on every dataset of a batch with one shared set of options,
on any ``concurrent.futures.Executor`` or a ``dask.distributed.Client`` (Dask is not
imported by this module), and return the results in input order.

Reproducibility: dataset ``i`` is seeded by child ``i`` of
``numpy.random.SeedSequence(seed)`` and runs with one BLAS thread, so its result depends
only on ``seed``, ``i``, the dataset and the options: not on the executor, the number of
workers, the order in which tasks finish, the BLAS threading or the size of the batch.

``local_cluster(n_workers)`` opens a ``dask.distributed.Client`` of a new local cluster
of single-threaded worker processes (a context manager; needs
``bayesdsm[distributed]``), the executor the command line's ``--workers`` and the
studies use.
"""

from __future__ import annotations

import traceback
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ._executor import as_executor, local_cluster, run_tasks
from .types import Failure

if TYPE_CHECKING:
    from .criticism import Critique
    from .posterior import Identification

__all__ = ["identify_many", "criticize_many", "Failure", "local_cluster"]


def identify_many(
    datasets: Iterable[Any],
    *,
    executor: object = None,
    seed: int | np.random.Generator | None = None,
    progress: bool = False,
    **options: Any,
) -> list[Identification | Failure]:
    """:func:`bayesdsm.identify` on every dataset of a batch, in input order.

    Parameters
    ----------
    datasets : iterable
        Each an ``(H, freqs)`` pair (``H`` of shape (n_freq, n, n), complex, convention
        ``exp(+jωt)``; ``freqs`` (n_freq,) in Hz), called as ``identify(H, freqs, ...)``,
        or any other object ``identify`` takes as its first argument (``FRFData``,
        ``FRFEstimate``), called as ``identify(data, ...)``.
    executor : None, concurrent.futures.Executor or dask.distributed.Client
        ``None`` runs serially in this process. A process pool or a Dask client needs
        datasets, options and results that pickle (arrays and the result objects do).
    seed : int or numpy.random.Generator, optional
        Dataset ``i`` gets ``numpy.random.default_rng(SeedSequence(seed).spawn(n)[i])``
        (a Generator is first reduced to a SeedSequence by four draws from it). The same
        seed gives bit-identical results whatever ran them.
    progress : bool
        Show a progress bar of completed datasets (not the per-dataset sampler bar).
    **options
        Passed to every ``identify`` call (``kind``, ``model``, ``likelihood``,
        ``noise``, ``order``, sampler options such as ``max_steps``).

    Returns
    -------
    list of Identification or Failure
        One entry per dataset; a dataset that raised holds a :class:`bayesdsm.Failure`
        (its index, error type and message) and the others are unaffected.

    Raises
    ------
    TypeError, ValueError
        For a malformed ``datasets``, ``executor``, ``seed`` or ``progress``, before any
        work. Options are checked by ``identify`` itself: a bad option makes every
        dataset a ``Failure``.

    Notes
    -----
    The calling process runs with one BLAS thread for the duration of the batch (and each
    task sent to another process limits that process while it runs).

    Warnings raised inside a task (e.g. ``ConvergenceWarning``) follow the warning
    filters of the process that runs it: in worker processes they go to the worker's
    stderr; a filter that turns them into errors turns the dataset into a ``Failure``.
    Check ``Identification.converged`` on the results.
    """
    return _many("identify", datasets, executor, seed, progress, options, "bayesdsm.identify_many")


def criticize_many(
    datasets: Iterable[Any],
    *,
    executor: object = None,
    seed: int | np.random.Generator | None = None,
    progress: bool = False,
    **options: Any,
) -> list[Critique | Failure]:
    """:func:`bayesdsm.criticize` on every dataset of a batch, in input order.

    Parameters, seeding, failures and executors as in :func:`identify_many`;
    ``options`` (``kind``, ``noise``, ``effects``, ``settings``) go to every
    ``criticize`` call.

    Returns
    -------
    list of Critique or Failure
    """
    return _many("criticize", datasets, executor, seed, progress, options, "bayesdsm.criticize_many")


def _many(name, datasets, executor, seed, progress, options, desc) -> list:
    items = _datasets(datasets)
    pool = as_executor(executor)
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be a bool; received {progress!r}")
    seqs = _root(seed).spawn(len(items))  # last: a Generator seed is drawn from only here
    tasks = [(name, i, d, s, options) for i, (d, s) in enumerate(zip(items, seqs, strict=True))]
    return run_tasks(_one, tasks, pool, progress=progress, desc=desc, on_error=_failure)


def _one(name: str, index: int, data: object, seq: np.random.SeedSequence, options: Mapping) -> object:
    """One dataset: ``bayesdsm.<name>``'s result, or a ``Failure`` with the traceback."""
    import bayesdsm  # by name: the task pickles without the function object

    fn = getattr(bayesdsm, name)
    rng = np.random.default_rng(seq)
    try:
        if isinstance(data, (tuple, list)):
            return fn(data[0], data[1], seed=rng, **options)
        return fn(data, seed=rng, **options)
    except Exception as exc:  # noqa: BLE001 - a failed dataset must not abort the batch
        return _failure(index, exc)


def _failure(index: int, exc: BaseException) -> Failure:
    tb = "".join(traceback.format_exception(exc))
    return Failure(index, type(exc).__name__, str(exc), tb)


def _datasets(datasets: object) -> list:
    hint = "an iterable of (H, freqs) pairs, FRFData or FRFEstimate"
    if isinstance(datasets, (str, bytes, np.ndarray, Mapping)) or not isinstance(datasets, Iterable):
        raise TypeError(f"datasets must be {hint}; received {type(datasets).__name__}")
    items = list(datasets)
    if not items:
        raise ValueError("datasets must hold at least one dataset; received an empty iterable")
    for i, d in enumerate(items):
        if isinstance(d, (tuple, list)):
            if len(d) != 2:
                raise ValueError(f"datasets[{i}] must be an (H, freqs) pair; received length {len(d)}")
        elif d is None or isinstance(d, (np.ndarray, str, bytes, int, float, complex)):
            raise TypeError(
                f"datasets[{i}] must be an (H, freqs) pair, an FRFData or an FRFEstimate; "
                f"received {type(d).__name__} (for one dataset pass [(H, freqs)])"
            )
    return items


def _root(seed: object) -> np.random.SeedSequence:
    if isinstance(seed, np.random.Generator):
        return np.random.SeedSequence(seed.integers(0, 2**63, size=4).tolist())
    if seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
        if seed is not None and seed < 0:
            raise ValueError(f"seed must be a non-negative int; received {seed}")
        return np.random.SeedSequence(None if seed is None else int(seed))
    raise TypeError(f"seed must be an int, a numpy.random.Generator or None; received {seed!r}")
