"""``identify(..., method="laplace")``: the Laplace approximation at the posterior mode.

The draws are ``θ̂ + L z`` (``z`` standard normal, seeded through ``seed``) inside the
prior's support; the result is the same :class:`bayesdsm.Identification` as the
sampler's, with its model check, and diagnostics that claim no R-hat or ESS.
"""

import importlib
import warnings

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.model.layout import Layout
from bayesdsm.propagation import dsm_data
from bayesdsm.testsim import acquire

identify_module = importlib.import_module("bayesdsm.posterior.identify")  # the module
FAST = {"n_ensembles": 4, "max_draws": 250}  # 1000 independent draws


def _chain():
    M, K = bd.chain([1.0, 1.5, 1.0], [1e5, 1.2e5, 1e5])
    return bd.System(M, K, bd.modal_damping(M, K, 0.02))


def _data(rel: float, seed: int = 1, n: int = 120):
    system = _chain()
    f = np.linspace(5.0, 110.0, n)
    H = system.frf(f)
    sd = rel * np.abs(H)
    return system, f, bd.add_noise(H, sd, seed=seed), sd


def test_laplace_recovers_c_from_a_simulated_impact_test():
    # time-domain roving-hammer test (testsim.acquire: simulated 8x faster, decimated,
    # H1, exponential window read from the estimate), not the model's own noise: the
    # posterior mean must sit within 10 % of the window's 2M/tau damping of the truth,
    # the bound the sampler meets in test_identify_window (ignoring the window leaves
    # 100 % of it)
    system = _chain()
    est = acquire(system, test="impact", n_averages=3, seed=1)
    bias = np.max(np.abs(2 * system.M / est.exponential_tau))
    r = bd.identify(est, band=(5.0, 100.0), seed=0, method="laplace", **FAST)
    assert isinstance(r, bd.Identification) and r.method == "laplace"
    assert r.noise_model == "estimate" and "FRFEstimate" in r.noise_model_reason
    assert np.max(np.abs(r.mean("C") - system.C)) < 0.1 * bias


def test_laplace_on_nearly_exact_data_is_the_truth_and_is_checked():
    # 1e-6 relative noise: the posterior sd of C is of order 1e-6 of C, so the mean is
    # within 1e-4 of C's largest element (the bound of test_identify_window's exact
    # case); the model check still runs and passes (data from the model)
    system, f, H, sd = _data(1e-6)
    r = bd.identify(H, f, noise=sd, seed=0, method="laplace", **FAST)
    assert np.max(np.abs(r.mean("C") - system.C)) < 1e-4 * np.max(np.abs(system.C))
    assert r.adequacy is not None and r.adequate
    # honest diagnostics: no sampler ran, so no R-hat or ESS is claimed
    a = r.idata.attrs
    assert a["method"] == "laplace" and "laplace" in a["converged_means"]
    assert np.isnan(r.rhat_max) and np.isnan(r.ess_min)
    assert "n_walkers" not in a and a["laplace_inside"] == 1.0 and r.converged
    assert {"posterior", "log_likelihood", "sample_stats", "observed_data", "adequacy"} <= set(
        r.idata.children
    )
    assert r.draws("C").shape == (1000, 3, 3)
    assert r.idata["log_likelihood"]["H"].shape == (4, 250, f.size)
    assert np.isfinite(r.idata["log_likelihood"]["H"].values).all()


def test_laplace_draws_have_the_mode_and_covariance_they_are_drawn_from(monkeypatch):
    # the mode and covariance root identify hands to laplace_draws, recorded; 1 % noise
    # on a well-damped chain: every draw falls inside the support (laplace_inside 1), so
    # the draws are exactly N(theta_hat, L L^T) samples and their whitened values
    # z = L^-1 (theta - theta_hat) are N(0, I)
    seen = {}
    real = identify_module.laplace_draws

    def spy(pointwise, theta_hat, root, *args, **kw):
        seen["theta_hat"], seen["root"] = theta_hat.copy(), root.copy()
        out = real(pointwise, theta_hat, root, *args, **kw)
        seen["theta"] = out.theta
        return out

    monkeypatch.setattr(identify_module, "laplace_draws", spy)
    system, f, H, sd = _data(0.01)
    r = bd.identify(H, f, noise=sd, seed=3, method="laplace", n_ensembles=4, max_draws=1000)
    assert r.idata.attrs["laplace_inside"] == 1.0
    th = seen["theta"].reshape(-1, seen["theta_hat"].size)
    N, d = th.shape
    z = np.linalg.solve(seen["root"], (th - seen["theta_hat"]).T).T
    # mean of N = 4000 N(0,1): sd 1/sqrt(N); 4.5 sd over d = 18 coordinates fails with
    # probability < 18 * 6.8e-6 = 1.2e-4
    assert np.max(np.abs(z.mean(axis=0))) < 4.5 / np.sqrt(N)
    # sample covariance of N(0, I): each entry has sd <= sqrt(2/N) (diagonal), 1/sqrt(N)
    # off it; 5 of those over the 171 distinct entries fails with probability < 1e-4
    cov = np.cov(z, rowvar=False)
    assert np.max(np.abs(cov - np.eye(d))) < 5 * np.sqrt(2.0 / N)
    # and the posterior's C is those draws' C: its mean the mode's C within 4.5 sd/sqrt(N)
    C_hat = r.idata["posterior"]["C"].values.reshape(N, 3, 3)
    layout_C = C_hat.mean(axis=0)
    sd_C = C_hat.std(axis=0)
    mode = Layout(3, (("K", 1), ("M", 1), ("C", 1)), False).unpack(seen["theta_hat"])
    assert np.all(np.abs(layout_C - mode["C"]) < 4.5 * sd_C / np.sqrt(N))


def test_laplace_draws_stay_inside_the_support_of_a_free_free_chain():
    # free-free chain, dashpots between the masses only: C is PSD with the rigid-body
    # mode (the uniform vector) in its null space, so the mode of C sits at the cone's
    # edge (its rigid-body damping within a few sd of 0, projected there if negative)
    # and the Gaussian at it puts mass outside the support. The draws kept must all be
    # PSD (L = wC), and the model check must not call the fit non-passive
    n = 3
    M, K = bd.chain([1.0, 1.5, 0.8], [1e5, 1.4e5], grounded=(False, False))
    _, C = bd.chain(np.ones(n), [2.0, 3.0], grounded=(False, False))
    system = bd.System(M, K, C)
    f = np.linspace(20.0, 150.0, 120)
    H = system.frf(f)
    sd = 0.01 * np.abs(H)
    r = bd.identify(bd.add_noise(H, sd, seed=2), f, noise=sd, seed=0, method="laplace", **FAST)
    lam = np.linalg.eigvalsh(r.draws("C")).min(axis=-1)
    assert np.all(lam >= 0)
    # a mode within 3 sd of the edge leaves >= 0.13 % of 1000 draws outside on average
    # in that direction alone; all inside would mean the truncation never acted
    assert r.idata.attrs["laplace_inside"] < 1.0
    assert not any("negative eigenvalue" in x for x in r.adequacy.reasons)


def test_laplace_with_a_prior_is_centred_on_the_posterior_mode():
    # a Wishart prior with dof 1e5 (coefficient of variation sqrt(2/1e5) = 0.45 % per
    # diagonal element) around the true M, K and 1.3x the true C, against 10 % noise
    # (C's posterior sd without the prior several %): the posterior, and so its
    # Laplace draws, must sit near the prior's C, not the data's; lp adds the prior
    system, f, H, sd = _data(0.1)
    ref = {"M": system.M, "K": system.K, "C": 1.3 * system.C}
    pr = bd.Prior(**ref, dof=1e5, noise_median=1.0, noise_log_sd=1.0)
    r = bd.identify(H, f, noise=sd, seed=0, prior=pr, method="laplace", **FAST)
    C = r.mean("C")
    assert np.max(np.abs(C - ref["C"])) < 0.25 * np.max(np.abs(C - system.C))
    ll = r.idata["log_likelihood"]["H"].values.sum(axis=-1)
    lp = r.idata["sample_stats"]["lp"].values
    assert np.all(np.isfinite(lp)) and np.ptp(lp - ll) > 0  # the prior's density varies


def test_same_seed_same_bits_and_another_seed_other_draws():
    system, f, H, sd = _data(0.01)

    def run(seed):
        return bd.identify(H, f, noise=sd, seed=seed, method="laplace", **FAST)

    a, b, c = run(7), run(7), run(8)
    for name in a.var_names:
        assert np.array_equal(a.draws(name), b.draws(name))
    assert np.array_equal(a.idata["log_likelihood"]["H"].values, b.idata["log_likelihood"]["H"].values)
    assert not np.array_equal(a.draws("C"), c.draws("C"))
    # a Generator seeds it as an int does
    g = bd.identify(H, f, noise=sd, seed=np.random.default_rng(7), method="laplace", **FAST)
    assert np.array_equal(a.draws("C"), g.draws("C"))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"method": "nuts"}, "method must be one of"),
        ({"method": None}, "method must be one of"),
        ({"method": "laplace", "n_walkers": 40}, r"\['n_walkers'\].*method='laplace'"),
        ({"method": "laplace", "max_steps": 100, "min_ess": 5}, r"\['max_steps', 'min_ess'\]"),
        ({"method": "laplace", "n_draws": 100}, "unknown sampler option"),
        ({"method": "laplace", "max_draws": 3}, "max_draws"),
    ],
)
def test_bad_method_arguments_are_refused_naming_them(kwargs, match, monkeypatch):
    # refused before any work: the mode fit must never be reached
    def boom(*a, **k):
        raise AssertionError("work started before the arguments were checked")

    monkeypatch.setattr(identify_module, "fit_stiffness", boom)
    _, f, H, sd = _data(0.01, n=40)
    with pytest.raises(ValueError, match=match):
        bd.identify(H, f, noise=sd, seed=0, **kwargs)


def test_laplace_of_the_dsm_likelihood_with_known_noise_is_the_exact_posterior():
    # likelihood="dsm" with the noise given: y_t(w) = w C_t + e, e ~ N(0, var_t(w))
    # (dsm_data's first-order variance), flat prior, so the posterior of every
    # upper-triangle element is exactly Gaussian: mean sum(w y/var)/sum(w^2/var), variance
    # 1/sum(w^2/var) (weighted least squares, written here, not identify's code path)
    system, f, H, sd = _data(0.003)
    r = bd.identify(
        H, f, noise=sd, likelihood="dsm", seed=5, method="laplace", n_ensembles=4, max_draws=1000
    )
    y, var = dsm_data(H, sd)
    w = 2 * np.pi * f[:, None]
    prec = np.sum(w**2 / var, axis=0)
    mean, post_sd = np.sum(w * y / var, axis=0) / prec, 1.0 / np.sqrt(prec)
    iu = np.triu_indices(3)
    draws = r.draws("C")[:, iu[0], iu[1]]
    N = draws.shape[0]
    # mean of 4000 draws: sd post_sd/sqrt(N); 4.5 of them over 6 elements: p < 4e-5
    assert np.all(np.abs(draws.mean(axis=0) - mean) < 4.5 * post_sd / np.sqrt(N))
    # sample sd of N Gaussian draws: relative sd 1/sqrt(2N) = 0.011; 5 of them: 0.056
    assert np.all(np.abs(draws.std(axis=0) / post_sd - 1) < 5 / np.sqrt(2 * N))
    assert r.adequacy is not None and r.noise_model == "given"
    # the DSM posterior covers the truth of this dataset (0.3 % noise, 120 lines): each
    # element's standardised error is N(0, 1), so none beyond 4.5 (p < 4e-5 over 6)
    assert np.all(np.abs(mean - system.C[iu]) < 4.5 * post_sd)


def test_laplace_under_the_noise_choice_reports_the_chosen_model():
    # noise=None: every error model fitted and one chosen, as for the sampler; the reason
    # is the comparison's (block PSIS-LOO), not a sampler's
    _, f, H, _ = _data(0.01, n=80)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.ModelInadequacyWarning)
        r = bd.identify(H, f, seed=0, method="laplace", **FAST)
    assert r.noise_model in identify_module.NOISE_MODELS
    assert "ELPD" in r.noise_model_reason
    assert np.isnan(r.rhat_max)
