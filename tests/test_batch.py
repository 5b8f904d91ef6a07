"""Batches of identifications: input order, failures in place, seeding and executors.

The reference for every executor is the serial run in this process: the same seed must
give the same bits (every posterior draw and pointwise log-likelihood), whichever
executor ran the datasets and however many workers it has. Datasets are 2-dof chains
on 40 lines and the sampler is kept short (the draws need not converge to be compared
bit for bit), so that the whole file stays within a few seconds of CI plus the start
of the worker processes.
"""

import multiprocessing
import pickle
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import _executor
from bayesdsm import noise as noise_mod
from bayesdsm.systems import random_system

pytestmark = pytest.mark.filterwarnings("ignore::bayesdsm.ConvergenceWarning")

#: Short runs: the bits are compared, not the posterior (it is not converged). The
#: DSM-domain likelihood is the cheap one; the FRF-domain one (least-squares start, more
#: BLAS work) is checked on two datasets in the thread-pool test.
CHEAP = {
    "likelihood": "dsm",
    "noise": 1e-3,
    "max_steps": 100,
    "min_ess": 5,
    "n_ensembles": 2,
    "max_draws": 20,
}
FRF = CHEAP | {"likelihood": "frf", "max_steps": 50}


def dataset(i, n_freq=40):
    s = random_system(2, seed=100 + i)
    fn = s.natural_frequencies()
    f = np.linspace(0.5 * fn[0], 1.3 * fn[-1], n_freq)
    H0 = s.frf(f)
    return bd.add_noise(H0, 1e-3 * np.abs(H0), seed=i), f


DATA = [dataset(i) for i in range(3)]


def assert_same_bits(a, b):
    assert isinstance(a, bd.Identification) and isinstance(b, bd.Identification)
    assert a.var_names == b.var_names
    for name in a.var_names:
        np.testing.assert_array_equal(a.draws(name), b.draws(name), err_msg=name)
    np.testing.assert_array_equal(
        a.idata["log_likelihood"]["H"].values, b.idata["log_likelihood"]["H"].values
    )


def assert_batches_equal(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert_same_bits(g, w)


@pytest.fixture(scope="module")
def serial():
    """The reference: three identifications, serially, seed 7."""
    return bd.identify_many(DATA, seed=7, **CHEAP)


def test_results_in_input_order_with_spawned_seeds(serial):
    assert [type(r) for r in serial] == [bd.Identification] * 3
    seqs = np.random.SeedSequence(7).spawn(3)
    for i in (0, 2):  # dataset i is identify(..., seed=default_rng(child i))
        one = bd.identify(*DATA[i], seed=np.random.default_rng(seqs[i]), **CHEAP)
        assert_same_bits(serial[i], one)


def test_same_seed_same_bits_other_seed_other_bits(serial):
    assert_batches_equal(bd.identify_many(DATA[:1], seed=7, **CHEAP), serial[:1])
    other = bd.identify_many(DATA[:1], seed=8, **CHEAP)
    assert not np.array_equal(other[0].draws("C"), serial[0].draws("C"))
    # a dataset's seed depends on its index only, not on the size of the batch
    assert_same_bits(bd.identify_many(DATA[:2], seed=7, **CHEAP)[1], serial[1])
    # the same dataset twice gets two different streams
    twice = bd.identify_many([DATA[0], DATA[0]], seed=7, **CHEAP)
    assert not np.array_equal(twice[0].draws("C"), twice[1].draws("C"))
    # a Generator seed is reproducible
    g = [bd.identify_many(DATA[:1], seed=np.random.default_rng(3), **CHEAP)[0] for _ in range(2)]
    assert_same_bits(*g)


def test_a_thread_pool_gives_the_serial_bits(serial):
    frf = bd.identify_many(DATA[:2], seed=7, **FRF)
    with ThreadPoolExecutor(max_workers=2) as pool:
        assert_batches_equal(bd.identify_many(DATA, seed=7, executor=pool, **CHEAP), serial)
        assert_batches_equal(bd.identify_many(DATA[:2], seed=7, executor=pool, **FRF), frf)


@pytest.mark.slow
def test_a_process_pool_gives_the_serial_bits(serial):
    # Slow only for the start of two spawned interpreters (each imports bayesdsm); the
    # Dask test below covers the process boundary in CI.
    spawn = multiprocessing.get_context("spawn")  # fork from a threaded process is unsafe
    with ProcessPoolExecutor(max_workers=2, mp_context=spawn) as pool:
        assert_batches_equal(bd.identify_many(DATA, seed=7, executor=pool, **CHEAP), serial)


def test_dask_local_cluster_gives_the_serial_bits(serial):
    distributed = pytest.importorskip("distributed")
    # LocalCluster(n_workers=2, threads_per_worker=1, processes=True), HTTP server on a
    # free port, closed by the with block even when an assertion fails
    with _executor.local_cluster(2) as client:
        assert isinstance(client, distributed.Client)
        got = bd.identify_many(DATA, seed=7, executor=client, progress=True, **CHEAP)
        assert_batches_equal(got, serial)
        assert len(client.scheduler_info()["workers"]) == 2
        # monte_carlo on the same cluster: one group of 32 realisations per task
        H, f = DATA[0]
        kw = {"level": 1e-3, "n_real": 100, "seed": 4}
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(noise_mod, "_TASK_ELEMENTS", 1)
            mc = bd.monte_carlo(H, f, executor=client, **kw)
        ref = bd.monte_carlo(H, f, workers=1, **kw)
        for name in ("C", "K", "M", "L_mean", "L_std", "L_quantiles"):
            np.testing.assert_array_equal(getattr(mc, name), getattr(ref, name), err_msg=name)


def test_a_failing_dataset_is_a_failure_in_its_place(serial):
    H, f = DATA[1]
    bad = (H, f[:-1])  # freqs of the wrong length
    with ThreadPoolExecutor(max_workers=2) as pool:
        got = bd.identify_many([DATA[0], bad, DATA[2], object()], seed=7, executor=pool, **CHEAP)
    assert isinstance(got[1], bd.Failure) and got[1].index == 1
    assert got[1].error == "ValueError" and "freqs" in got[1].message
    assert "Traceback" in got[1].traceback and "freqs" in str(got[1])
    assert isinstance(got[3], bd.Failure) and got[3].index == 3 and got[3].error == "TypeError"
    # the others are untouched: the bits of the batch without the failures
    assert_same_bits(got[0], serial[0])
    assert_same_bits(got[2], serial[2])
    # a bad option fails every dataset, each in its place
    opt = bd.identify_many(DATA[:2], seed=7, model="nope")
    assert [(r.index, r.error) for r in opt] == [(0, "ValueError"), (1, "ValueError")]


@pytest.mark.filterwarnings("ignore:Estimated shape parameter of Pareto:UserWarning")
def test_criticize_many_is_criticize_per_dataset():
    opts = {"effects": ["structural_damping"]}
    got = bd.criticize_many(DATA[:2], seed=3, **opts)
    with ThreadPoolExecutor(max_workers=2) as pool:
        par = bd.criticize_many(DATA[:2], seed=3, executor=pool, **opts)
    seqs = np.random.SeedSequence(3).spawn(2)
    one = bd.criticize(*DATA[1], seed=np.random.default_rng(seqs[1]), **opts)
    assert [type(c) for c in got] == [bd.Critique] * 2
    for a, b in zip(got, par, strict=True):
        assert a.cause == b.cause
        assert_same_bits(a.base, b.base)
    assert_same_bits(got[1].base, one.base)
    assert got[1].cause == one.cause


def test_results_pickle_losslessly(serial):
    back = pickle.loads(pickle.dumps(serial[0]))
    assert_same_bits(back, serial[0])
    assert back.idata.attrs.keys() == serial[0].idata.attrs.keys()
    f = bd.Failure(2, "ValueError", "freqs must be ...", "Traceback ...")
    assert pickle.loads(pickle.dumps(f)) == f


def test_progress_bar_counts_datasets(capsys):
    bd.identify_many(DATA[:2], seed=1, progress=True, **CHEAP)
    assert "2/2" in capsys.readouterr().err


def test_every_task_runs_with_one_blas_thread():
    def blas_threads():
        from threadpoolctl import threadpool_info

        return max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")

    with ThreadPoolExecutor(max_workers=2) as pool:
        for ex in (None, pool):
            assert _executor.run_tasks(blas_threads, [()] * 3, ex) == [1, 1, 1]


H0, F0 = DATA[0]


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"datasets": (H0, F0)}, TypeError, r"datasets\[0\] must be an \(H, freqs\) pair"),
        ({"datasets": H0}, TypeError, "datasets must be an iterable"),
        ({"datasets": 5}, TypeError, "datasets must be an iterable"),
        ({"datasets": []}, ValueError, "datasets must hold at least one"),
        ({"datasets": [(H0,)]}, ValueError, r"datasets\[0\] must be an \(H, freqs\) pair"),
        ({"executor": "local"}, TypeError, "executor must be None, a concurrent.futures"),
        ({"executor": 2}, TypeError, "executor must be None"),
        ({"seed": -1}, ValueError, "seed must be a non-negative int"),
        ({"seed": 1.5}, TypeError, "seed must be an int"),
        ({"seed": True}, TypeError, "seed must be an int"),
        ({"progress": "yes"}, TypeError, "progress must be a bool"),
    ],
)
@pytest.mark.parametrize("fn", [bd.identify_many, bd.criticize_many])
def test_rejects_bad_batch_arguments(fn, kwargs, exc, match):
    kw = {"datasets": DATA[:1]} | kwargs
    with pytest.raises(exc, match=match):
        fn(kw.pop("datasets"), **kw)


def test_imports_without_dask():
    # Blocking the import is harsher than not installing it, and xarray (which finds
    # dask installed here) then fails inside identify: so only the import and the
    # boundary of the batch functions are run with dask blocked.
    code = (
        "import sys\n"
        "sys.modules['dask'] = None\n"
        "sys.modules['distributed'] = None\n"
        "import bayesdsm as bd\n"
        "try:\n"
        "    bd.identify_many([], executor=None)\n"
        "except ValueError as e:\n"
        "    assert 'datasets' in str(e)\n"
        "assert bd.Failure(0, 'E', 'm').index == 0\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
