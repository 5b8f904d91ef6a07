"""Benchmark of bayesdsm.identify_many on a local Dask cluster against the serial run.

16 FRF-domain identifications of the seed's 4-dof chain (240 lines, 0.1 % noise known,
the default sampler: converged posteriors), serially in this process and on a
``LocalCluster`` of 2 single-threaded worker processes that is already running (its
start-up and the workers' first import of bayesdsm are timed apart; the cluster is made
by ``bayesdsm._executor.local_cluster``, without Dask's default ``MALLOC_TRIM_THRESHOLD_``
in the workers, which costs identify 1.6x CPU time; ``--dask-malloc`` keeps it). Also measured: the
scheduler overhead per task (trivial tasks through the same path), the cost of moving one
result back (pickle, the bytes a worker sends), and from these the projected throughput
for N workers and the task time below which distribution does not pay.

    python benchmarks/bench_batch.py [--quick] [--workers 2]

Timings are from a shared machine: the ratios are the meaningful part.
"""

import argparse
import pickle
import time
import warnings
from contextlib import contextmanager

import numpy as np

import bayesdsm
from bayesdsm._executor import as_executor, local_cluster, run_tasks


@contextmanager
def plain_cluster(n_workers):
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def noop(i):
    return i


def warm(_):
    """Import what identify imports lazily (arviz, emcee) on the worker."""
    import arviz  # noqa: F401
    import emcee  # noqa: F401

    return 0


def datasets(n):
    s = bayesdsm.seed_4dof()
    f = np.linspace(5.0, 120.0, 240)
    H0 = s.frf(f)
    return [(bayesdsm.add_noise(H0, 1e-3 * np.abs(H0), seed=100 + i), f) for i in range(n)]


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def same_bits(a, b):
    return all(
        np.array_equal(x.draws(v), y.draws(v)) for x, y in zip(a, b, strict=True) for v in x.var_names
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="4 datasets instead of 16")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dask-malloc", action="store_true", help="plain LocalCluster (Dask's env)")
    args = ap.parse_args()
    n = 4 if args.quick else 16
    data = datasets(n)
    opts = {"noise": 1e-3}
    warnings.simplefilter("ignore", bayesdsm.ConvergenceWarning)
    import arviz  # noqa: F401  - import once, outside the timings
    import emcee  # noqa: F401

    t = time.perf_counter()
    with (plain_cluster if args.dask_malloc else local_cluster)(args.workers) as client:
        t_start = time.perf_counter() - t
        _, t_warm = timed(lambda: client.gather(client.map(warm, range(4 * args.workers), pure=False)))
        print(
            f"cluster start-up ({args.workers} worker processes): {t_start:.1f} s, "
            f"then first import of bayesdsm/arviz/emcee on the workers: {t_warm:.1f} s"
        )

        c0 = time.process_time()
        serial, t_ser = timed(lambda: bayesdsm.identify_many(data, seed=0, **opts))
        cpu_ser = time.process_time() - c0
        w0 = client.run(time.process_time)
        dist, t_dist = timed(lambda: bayesdsm.identify_many(data, seed=0, executor=client, **opts))
        w1 = client.run(time.process_time)
        cpu_w = [w1[k] - w0[k] for k in w0]
        t_task = t_ser / n
        print(f"{n} identifications (4-dof, 240 lines, converged={all(r.converged for r in serial)}):")
        print(f"  serial, this process : {t_ser:7.1f} s  ({t_task:.2f} s per task)")
        print(
            f"  {args.workers} Dask workers       : {t_dist:7.1f} s  ({t_ser / t_dist:.2f}x; "
            f"ideal {args.workers}x; bits identical: {same_bits(serial, dist)})"
        )
        print(
            f"  CPU seconds: serial {cpu_ser:.1f}; per worker "
            + ", ".join(f"{c:.1f}" for c in cpu_w)
            + f" -> {cpu_ser / max(cpu_w):.2f}x if every worker has a free core (the wall-clock"
            " ratio above is what the machine's load left)"
        )

        pool = as_executor(client)
        m = 200
        run_tasks(noop, [(i,) for i in range(20)], pool)  # warm the path
        _, t_noop = timed(lambda: run_tasks(noop, [(i,) for i in range(m)], pool))
        overhead = t_noop / m
        blob = pickle.dumps(serial[0])
        _, t_pickle = timed(lambda: pickle.loads(pickle.dumps(serial[0])))
        print(
            f"scheduler overhead per task (trivial tasks, {m} through identify_many's path): "
            f"{1e3 * overhead:.1f} ms"
        )
        print(
            f"one result: {len(blob) / 1e6:.1f} MB pickled (Identification of the 4-dof "
            f"example), pickle + unpickle {1e3 * t_pickle:.0f} ms"
        )

    o = overhead + t_pickle  # per task: scheduling and moving the result
    print(
        f"projected throughput, tasks/s = min(N / (t + o), 1 / o), t = {t_task:.2f} s per "
        f"task, o = {1e3 * o:.0f} ms per task (overhead + result transfer):"
    )
    for workers in (1, 2, 4, 8, 16, 64, 256):
        rate = min(workers / (t_task + o), 1.0 / o)
        print(f"  N = {workers:4d}: {rate:8.2f} tasks/s  ({rate * t_task:6.1f}x serial)")
    print(f"  the scheduler saturates near N = (t + o)/o = {(t_task + o) / o:.0f} workers")
    print(
        f"distribution pays on N workers for tasks longer than o/(N - 1): {1e3 * o:.0f} ms on 2 "
        f"workers, {1e3 * o / 7:.0f} ms on 8 (plus the cluster start-up, once)"
    )


if __name__ == "__main__":
    main()
