"""The proper prior of ``identify`` (``bayesdsm.Prior``): densities, mode, hooks, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats

import bayesdsm as bd
from bayesdsm.errors import ConvergenceWarning, ModelInadequacyWarning
from bayesdsm.model import damping
from bayesdsm.model.layout import Layout
from bayesdsm.posterior.laplace import frf_mode
from bayesdsm.posterior.likelihood import FRFLikelihood
from bayesdsm.posterior.prior import log_posterior, posterior_mode
from bayesdsm.systems import random_system

FAST = {"n_ensembles": 2, "n_walkers": 16, "max_steps": 60, "min_ess": 20, "max_draws": 50}


def _prior(s: bd.System, dof=None) -> bd.Prior:
    return bd.Prior(M=s.M, K=s.K, C=s.C, dof=dof, noise_median=0.01, noise_log_sd=1.5)


def _pd(rng, n: int, scale: float) -> np.ndarray:
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T / n + 0.2 * np.eye(n))


@pytest.mark.parametrize("dof", [None, 4.0, 30.0])
def test_matrix_log_density_equals_scipy_wishart(dof):
    rng = np.random.default_rng(1)
    s = random_system(3, seed=2)
    pr = _prior(s, dof)
    for name, X0 in pr.matrices().items():
        ref = stats.wishart(df=pr.dof, scale=X0 / pr.dof)
        X = np.stack([ref.rvs(random_state=rng) for _ in range(5)] + [_pd(rng, 3, X0[0, 0])])
        np.testing.assert_allclose(
            pr.logpdf_matrix(name, X), ref.logpdf(np.moveaxis(X, 0, -1)), rtol=1e-10
        )


def test_vector_log_density_is_the_sum_of_scipy_densities_and_minus_inf_off_the_support():
    rng = np.random.default_rng(3)
    s = random_system(3, seed=4)
    pr = _prior(s, 12.0)
    lay = Layout(3, (("K", 1), ("M", 1), ("C", 1)), True)
    mats = {k: stats.wishart(df=12.0, scale=getattr(s, k) / 12.0).rvs(random_state=rng) for k in "KMC"}
    theta = lay.pack(mats, log_scale=np.log(0.02))
    expect = sum(stats.wishart(df=12.0, scale=getattr(s, k) / 12.0).logpdf(mats[k]) for k in "KMC")
    expect += stats.norm(np.log(0.01), 1.5).logpdf(np.log(0.02))
    np.testing.assert_allclose(pr.logpdf(theta, lay), expect, rtol=1e-10)
    bad = dict(mats, C=mats["C"] - 2 * np.linalg.eigvalsh(mats["C"])[-1] * np.eye(3))
    assert pr.logpdf(np.stack([theta, lay.pack(bad, 0.0)]), lay)[1] == -np.inf


def test_gradient_and_hessian_match_finite_differences():
    rng = np.random.default_rng(5)
    s = random_system(3, seed=6)
    pr = _prior(s, 9.0)
    lay = Layout(3, (("K", 1), ("M", 1), ("C", 1)), False)
    theta = lay.pack(
        {k: stats.wishart(df=9.0, scale=getattr(s, k) / 9.0).rvs(random_state=rng) for k in "KMC"}
    )
    g, H = pr.grad_hess(theta, lay)
    h = 1e-5 * lay.block_scale(theta)
    for i in range(theta.size):
        e = np.zeros(theta.size)
        e[i] = h[i]
        fd = (pr.logpdf(theta + e, lay) - pr.logpdf(theta - e, lay)) / (2 * h[i])
        np.testing.assert_allclose(g[i], fd, rtol=1e-5, atol=1e-6 * abs(g).max())
        g_p, _ = pr.grad_hess(theta + e, lay)
        g_m, _ = pr.grad_hess(theta - e, lay)
        np.testing.assert_allclose(
            H[:, i], (g_p - g_m) / (2 * h[i]), rtol=1e-4, atol=1e-6 * abs(H[:, i]).max()
        )


def test_draws_have_the_wishart_mean():
    """Mean of 1000 draws within 5 standard errors (CV √(2/ν) per diagonal element)."""
    s = random_system(3, seed=7)
    pr = _prior(s, 10.0)
    gen = np.random.default_rng(8)
    draws = [pr.sample(gen) for _ in range(1000)]
    for k in "KMC":
        X0 = getattr(s, k)
        mean = np.mean([d[k] for d in draws], axis=0)
        se = np.sqrt((X0**2 + np.outer(np.diag(X0), np.diag(X0))) / 10.0 / 1000)  # Wishart variance
        assert np.all(np.abs(mean - X0) <= 5 * se), k
    log_s = np.log([d["noise_scale"] for d in draws])
    assert abs(log_s.mean() - np.log(0.01)) < 5 * 1.5 / np.sqrt(1000)


@pytest.mark.parametrize("unknown", [False, True])
def test_posterior_mode_is_a_local_maximum_of_the_sampled_density(unknown):
    """Weak data (30 % noise, 12 lines) against a strong prior (ν = 400, reference 1.3 × truth)."""
    rng = np.random.default_rng(9)
    s = random_system(2, seed=10)
    fn = s.natural_frequencies()
    f = np.linspace(0.5 * fn[0], 1.3 * fn[-1], 12)
    w = 2 * np.pi * f
    H0 = s.frf(f)
    H = H0 + 0.3 * np.abs(H0) / np.sqrt(2) * (
        rng.standard_normal(H0.shape) + 1j * rng.standard_normal(H0.shape)
    )
    lay = Layout(2, (("K", 1), ("M", 1), ("C", 1)), unknown)
    dm = damping.get("viscous")
    sigma0 = np.abs(H) if unknown else 0.3 * np.abs(H)
    lik = FRFLikelihood(H, w, sigma0, lay, dm.psd_lines(w))
    theta0, root0 = frf_mode(lik, lay.pack({"K": s.K, "M": s.M, "C": s.C}, 0.0))
    pr = bd.Prior(M=1.3 * s.M, K=1.3 * s.K, C=1.3 * s.C, dof=400.0, noise_median=0.3, noise_log_sd=0.2)
    theta, root = posterior_mode(lik, pr, theta0, root0)
    logp = log_posterior(lik, pr)
    top = logp(theta[None])[0]
    assert np.isfinite(top) and top > logp(theta0[None])[0]
    steps = 0.05 * root.T  # along each column of the Laplace root
    assert np.all(logp(theta + steps) < top) and np.all(logp(theta - steps) < top)
    # the prior pulls K towards its reference, 1.3 × the truth
    assert np.trace(lay.unpack(theta)["K"]) > np.trace(lay.unpack(theta0)["K"])


@pytest.fixture(scope="module")
def small():
    rng = np.random.default_rng(11)
    s = random_system(2, seed=12)
    fn = s.natural_frequencies()
    f = np.linspace(0.5 * fn[0], 1.3 * fn[-1], 40)
    H0 = s.frf(f)
    H = H0 + 0.01 * np.abs(H0) / np.sqrt(2) * (
        rng.standard_normal(H0.shape) + 1j * rng.standard_normal(H0.shape)
    )
    return s, f, H


def _quiet(call):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", ModelInadequacyWarning)
        warnings.simplefilter("ignore", bd.ConventionWarning)  # heavy noise trips the sign check
        return call()


def test_prior_none_is_bit_identical_to_no_prior(small):
    s, f, H = small
    a = _quiet(lambda: bd.identify(H, f, noise=0.01, seed=3, **FAST))
    b = _quiet(lambda: bd.identify(H, f, noise=0.01, seed=3, prior=None, **FAST))
    np.testing.assert_array_equal(a.draws("C"), b.draws("C"))
    np.testing.assert_array_equal(a.draws("K"), b.draws("K"))
    assert "prior" not in b.idata.attrs


def test_identify_with_a_prior_runs_and_records_it(small):
    s, f, H = small
    res = _quiet(lambda: bd.identify(H, f, noise="relative", seed=3, prior=_prior(s), **FAST))
    assert "Wishart" in res.idata.attrs["prior"]
    C = res.mean("C")
    assert np.all(np.abs(C - s.C) <= 0.2 * np.abs(s.C).max())  # 1 % noise: C within 20 %
    assert np.all(np.linalg.eigvalsh(res.draws("C")) > 0)  # the Wishart's support


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"likelihood": "dsm"}, "prior needs likelihood='frf'"),
        ({"model": "poly", "order": 1}, "prior has no distribution"),
        ({"model": "structural"}, "prior has no reference D"),
    ],
)
def test_identify_refuses_a_prior_that_does_not_fit_the_model(small, kwargs, match):
    s, f, H = small
    with pytest.raises(ValueError, match=match):
        bd.identify(H, f, noise=0.01, prior=_prior(s), **kwargs)


def test_identify_refuses_a_prior_of_another_size_or_type(small):
    s, f, H = small
    big = random_system(3, seed=1)
    with pytest.raises(ValueError, match="prior's matrices are 3×3"):
        bd.identify(H, f, noise=0.01, prior=_prior(big))
    with pytest.raises(TypeError, match="prior must be a bayesdsm.Prior"):
        bd.identify(H, f, noise=0.01, prior={"M": s.M})


@pytest.mark.parametrize(
    "change, match",
    [
        ({"M": None}, "M is required"),
        ({"K": -np.eye(2)}, "K must be positive definite"),
        ({"C": np.ones((2, 3))}, "C must be a square matrix"),
        ({"C": np.eye(3)}, "C is 3×3, M is 2×2"),
        ({"C": np.array([[1.0, 0.1], [0.0, 1.0]])}, "C must be finite and symmetric"),
        ({"dof": 2.5}, "dof must be finite and >= n \\+ 1 = 3"),
        ({"dof": "x"}, "dof must be a float"),
        ({"noise_log_sd": 0.0}, "noise_log_sd must be finite and > 0"),
        ({"noise_median": -1.0}, "noise_median must be finite and > 0"),
    ],
)
def test_prior_refuses_bad_arguments_naming_them(change, match):
    kw = {"M": np.eye(2), "K": 1e4 * np.eye(2), "C": np.eye(2)} | change
    with pytest.raises(ValueError, match=match):
        bd.Prior(**kw)


@pytest.mark.slow
def test_sbc_where_the_prior_matters():
    """SBC of the prior's machinery (mode, density, sampler) on the model's own noise.

    200 truths from a Wishart prior (ν = 30) around a 2-dof chain; 20 lines with
    complex noise of a fixed, known std (10 % of the reference's mean |H| per element:
    not a function of the truth), so that the prior shapes the posterior (the ratio of
    posterior to prior sd of C is printed). At 20 % the likelihood's least-squares fit
    of some datasets has net negative damping and ``identify`` refuses them, which would
    select the datasets. Ranks of C's 3 elements among 99 draws:
    chi-square on 10 bins (20 expected per bin) per element, Bonferroni over 3 at 1 %;
    the share of ranks in the two outer bins within 3 SE of 0.2 (one share per
    dataset; SE of the mean of 200 independent shares). About 4 min on one core.
    Measured (2026-12-21): chi-square p 0.43, 0.21, 0.0052 (C[11], near the 0.0033
    bound); outer share 0.145 ± 0.020 (2.75 SE below 0.2: slightly too wide, if
    anything; runs that did not converge are kept); posterior/prior sd 0.16–0.42.
    """
    ref = random_system(2, seed=3)
    fn = ref.natural_frequencies()
    f = np.linspace(0.6 * fn[0], 1.4 * fn[-1], 20)
    sigma = 0.1 * np.abs(ref.frf(f)).mean(axis=0) * np.ones((f.size, 1, 1))
    pr = bd.Prior(M=ref.M, K=ref.K, C=ref.C, dof=30.0)
    iu = np.triu_indices(2)
    prior_sd = np.sqrt((ref.C**2 + np.outer(np.diag(ref.C), np.diag(ref.C))) / 30.0)[iu]
    ranks, ratio = [], []
    for i in range(200):
        g = np.random.default_rng([7, i])
        th = pr.sample(g)
        H0 = bd.System(th["M"], th["K"], th["C"]).frf(f)
        H = H0 + sigma / np.sqrt(2) * (g.standard_normal(H0.shape) + 1j * g.standard_normal(H0.shape))
        res = _quiet(
            lambda H=H, g=g: bd.identify(
                H, f, noise=sigma, prior=pr, seed=g, max_steps=2000, min_ess=100
            )
        )
        d = res.draws("C")
        thin = d[np.linspace(0, d.shape[0] - 1, 99).astype(int)]
        ranks.append(np.sum(thin < th["C"], axis=0)[iu])
        ratio.append(d.std(axis=0)[iu] / prior_sd)
    ranks = np.array(ranks)
    bins = ranks * 10 // 100
    p = [stats.chisquare(np.bincount(b, minlength=10)).pvalue for b in bins.T]
    share = np.mean((bins == 0) | (bins == 9), axis=1)
    se = share.std(ddof=1) / np.sqrt(share.size)
    print(
        f"chi-square p {np.round(p, 4)}; outer share {share.mean():.3f} +- {se:.3f}; "
        f"posterior/prior sd {np.round(np.median(ratio, axis=0), 3)}"
    )
    assert min(p) > 0.01 / 3, p
    assert abs(share.mean() - 0.2) <= 3 * se, (share.mean(), se)
