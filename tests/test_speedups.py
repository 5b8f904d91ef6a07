"""Speed-ups that change nothing: remembered fits, one stacked PSIS call, batched autocorrelation."""

import numpy as np

import bayesdsm as bd
from bayesdsm.criticism.compare import loo_pointwise
from bayesdsm.model import damping
from bayesdsm.model.layout import Layout
from bayesdsm.posterior import noise_choice as nc
from bayesdsm.posterior.laplace import frf_mode
from bayesdsm.posterior.likelihood import FRFLikelihood


def _lik(rng):
    system = bd.seed_4dof()
    f = np.linspace(5.0, 110.0, 40)
    H0 = system.frf(f)
    H = H0 + 0.01 * np.abs(H0) / np.sqrt(2) * (
        rng.standard_normal(H0.shape) + 1j * rng.standard_normal(H0.shape)
    )
    layout = Layout(4, (("K", 1), ("M", 1), ("C", 1)), True)
    w = 2 * np.pi * f
    start = bd.dsm(H, f)
    mats = {"K": start.K, "M": start.M, "C": start.C}
    return FRFLikelihood(H, w, np.abs(H), layout, w[[0, -1]]), layout, mats


def test_remembered_fit_is_the_plain_fit_bit_for_bit(rng):
    lik, layout, mats = _lik(rng)
    theta0 = layout.pack(damping.project(mats))
    calls = {"n": 0}
    plain = lik.normal_equations

    def counted(theta):
        calls["n"] += 1
        return plain(theta)

    lik.normal_equations = counted
    a = frf_mode(lik, theta0)
    n_plain = calls["n"]
    calls["n"] = 0
    b = frf_mode(nc._Remembered(lik), theta0)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert calls["n"] < n_plain  # the repeated points are not recomputed


def test_stacked_psis_equals_one_call_per_candidate(rng):
    lls = {
        "a": rng.standard_normal((4, 50, 7)) * 2.0 - 30.0,
        "b": rng.standard_normal((4, 50, 7)) * 0.5 + rng.standard_normal(7) - 20.0,
        "c": rng.standard_normal((4, 40, 7)) - 25.0,  # other draw count: its own call
    }
    failed = []
    elpd, kmax = nc._block_loo(lls, failed)
    assert not failed
    for m, ll in lls.items():
        e, k = loo_pointwise(ll)
        np.testing.assert_array_equal(elpd[m], e)
        assert kmax[m] == k


def test_batched_integrated_time_equals_emcee(rng):
    import emcee

    from bayesdsm.posterior.sampler import integrated_time

    for n_t, n_w, d in ((22, 62, 30), (61, 16, 5), (7, 10, 3)):
        x = np.cumsum(rng.standard_normal((n_t, n_w, d)), axis=0) * 0.1
        x += rng.standard_normal(x.shape)
        x[:, 3, 1] = 2.5  # a walker that has not moved: NaN for that parameter
        with np.errstate(invalid="ignore", divide="ignore"):
            want = emcee.autocorr.integrated_time(x, tol=0, quiet=True)
            got = integrated_time(x)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0, equal_nan=True)
        assert np.isnan(got[1]) and np.all(np.isfinite(np.delete(got, 1)))
