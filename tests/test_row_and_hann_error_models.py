"""Error models of ``identify(noise=None)`` for a MIMO random test's H1 estimate.

``row``: ``σ²_ij = σ_i(f)² + r_i² mean_l |Δf ∂H_il/∂f|²`` (bayesdsm.model.error_models).
``leakage``: rows correlated, ``Σ(f) = diag σ_i² + R D Dᴴ R/n`` with ``D = Δf ∂H/∂f``
(bayesdsm.posterior.leakage).
``hann``: the model FRF seen through a Hann window of unknown record length ``T``
(bayesdsm.posterior.window_bias), with ``log T`` a parameter (fitted when named).
"""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import dsm
from bayesdsm.model import damping
from bayesdsm.model import error_models as em
from bayesdsm.model.layout import Layout
from bayesdsm.posterior import noise_choice as nc
from bayesdsm.posterior.leakage import fit_row_covariance, row_covariance
from bayesdsm.posterior.likelihood import FRFLikelihood
from bayesdsm.posterior.window_bias import hann_mode, smoothed
from bayesdsm.systems import chain


def _row_data(seed=0, F=200, n=3):
    rng = np.random.default_rng(seed)
    f = np.linspace(2.0, 80.0, F)
    w = 2 * np.pi * f
    M, K = chain([1.0, 1.5, 1.2], [4e4, 3e4, 2e4])
    H = np.linalg.inv(K - w[:, None, None] ** 2 * M + 1j * w[:, None, None] * (0.5 * M + 1e-4 * K))
    return rng, f, H


def test_row_model_gradient_matches_central_differences():
    rng, f, H = _row_data()
    m = em.make("row", np.abs(H), f, H)
    eta = m.start(np.abs(H) ** 2 * 1e-4) + rng.normal(0, 0.3, m.k)
    J = m.jac(eta)
    for k in range(m.k):
        d = np.zeros(m.k)
        d[k] = 1e-6
        num = (m.log_var(eta + d) - m.log_var(eta - d)) / 2e-6
        np.testing.assert_allclose(J[..., k], num, atol=1e-5)


def test_row_model_recovers_its_parameters_within_four_sd():
    # e2 = σ²(η)·Exp(1) is exactly the model's |e|² for circular complex Gaussian errors;
    # the maximum-likelihood η then lies within 4 sd (from the expected information) of
    # the truth in every component (a 4-sd bound per component: p < 1e-3 over 12)
    rng, f, H = _row_data()
    m = em.make("row", np.abs(H), f, H)
    e2_scale = np.abs(H).max() ** 2
    truth = m.start(np.full(H.shape, 1e-8 * e2_scale))
    truth[-m.n :] = np.log([3e-3, 1e-2, 5e-3])
    e2 = m.sigma(truth) ** 2 * rng.exponential(size=H.shape)
    eta = em.fit_eta(m, e2)
    sd = np.sqrt(np.diag(np.linalg.inv(em.fisher(m, truth))))
    assert np.all(np.abs(eta - truth) < 4 * sd), (eta - truth) / sd


def test_hann_model_recovers_c_and_the_record_length_of_hann_biased_data():
    # noise-free closed form of the Hann-biased FRF (hann_pole_factors) with T = 4 s,
    # and a 1e-5 noise floor so the error model's levels are off their prior's floor
    M, K = chain([1.0, 1.5, 1.2], [4e4, 3e4, 2e4])
    C = 0.4e-4 * K + 0.3 * M
    T = 4.0
    f = np.arange(4.0, 60.0, 0.5)
    w = 2 * np.pi * f
    Hb = smoothed({"M": M[None], "K": K[None], "C": C[None]}, w, np.array([np.log(T)]))[0]
    Hb = Hb.reshape(-1, 3, 3)
    rng = np.random.default_rng(0)
    sig = 1e-5 * np.abs(Hb).max(axis=(0, 2))[None, :, None] + 1e-5 * np.abs(Hb)
    H = Hb + sig * (rng.standard_normal(Hb.shape) + 1j * rng.standard_normal(Hb.shape)) / np.sqrt(2)
    dm = damping.get("viscous")
    layout = Layout(3, (("K", 1), ("M", 1), ("C", 1)), False)
    lik = FRFLikelihood(H, w, np.abs(H), layout, dm.psd_lines(w))
    start = layout.pack({"K": 1.01 * K, "M": M, "C": 1.3 * C})
    theta, _ = nc.frf_fit(lik, layout, dm, w, [layout.unpack(start)])
    without = np.abs(layout.unpack(theta)["C"] - C).max()
    cand = hann_mode(H, f, w, layout, dm, theta)
    got = np.abs(layout.unpack(cand.theta_hat[: layout.n_par])["C"] - C).max()
    # without the bias model the smoothed peaks read as extra damping: C is off by
    # 0.5 N s/m or more (the DSM too); with it, C to 5e-3 N s/m (C's diagonal 2-4 N s/m)
    assert without > 0.5 and np.abs(dsm(H, f).C - C).max() > 0.1
    assert got < 5e-3
    assert abs(np.exp(cand.theta_hat[-1]) / T - 1) < 1e-3
    assert cand.name == "hann" and cand.error.k == em.make("mixture", np.abs(H), f).k + 1


def test_leakage_covariance_recovers_its_parameters_within_four_sd():
    # residual columns drawn from CN(0, Σ(f; η)) (correlated rows): the maximum-likelihood
    # η (analytic gradient) lies within 4 sd of the truth in every component; the sd from
    # the spread of the estimate over 12 seeded repetitions (4 sd per component over 12:
    # p < 1e-3 for a Gaussian estimate)
    _, f, H = _row_data(F=120)
    m = em.make("row", np.abs(H), f, H)
    D = np.gradient(H, f, axis=0) * np.min(np.diff(f))
    # the sensors' level flat at 1 % of the mean |H|, comparable with the leakage part
    truth = m.start(np.full(H.shape, (1e-2 * np.abs(H).mean()) ** 2))
    truth[-m.n :] = np.log([0.03, 0.1, 0.05])
    L = np.linalg.cholesky(row_covariance(m, D, truth))
    est = []
    for seed in range(13):
        rng = np.random.default_rng([7, seed])
        z = (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)) / np.sqrt(2)
        est.append(fit_row_covariance(m, D, L @ z, truth + 0.2))
    est = np.array(est)
    sd = est[1:].std(axis=0)
    assert np.all(np.abs(est[0] - truth) < 4 * sd + 1e-3), (est[0] - truth) / sd


@pytest.mark.slow
def test_noise_none_beats_the_dsm_on_a_random_test_it_lost():
    # realistic_suite dataset 6 (testsim.acquire: MIMO random, Hann, H1, 8 averages,
    # fixed 3-dof chain): identify(H, noise=None) lost to the DSM (0.48 against 0.37
    # N s/m with the mixture, main at 1c48ed9); the leakage model is chosen and wins
    # (measured 0.059). The claim is issue 12's: never worse than the DSM.
    from realistic_suite import N_LINES, _acquire, config, lines, system_of

    cfg = config(6)
    system = system_of(cfg)
    est = _acquire(system, cfg, cfg["seed"])
    sel = lines(system, est.freqs, N_LINES)
    f = est.freqs[sel]
    H = est.H[sel] / (2j * np.pi * f)[:, None, None] ** 2
    g = np.random.default_rng(np.random.SeedSequence([2027, 6, 1]).spawn(3)[0])
    r = bd.identify(H, f, noise=None, seed=g, method="laplace")
    assert r.noise_model == "leakage"
    assert np.abs(r.mean("C") - system.C).max() < np.abs(dsm(H, f).C - system.C).max()


#: The random tests of studies/realistic_suite.py on which identify(H, noise=None) was
#: worse than the DSM regression in the --laplace run of 2026-12-21 (16 of 120).
LOST = (0, 3, 6, 9, 12, 42, 48, 54, 60, 72, 78, 84, 87, 90, 105, 108)


@pytest.mark.slow
def test_noise_none_loses_to_the_dsm_on_fewer_random_tests():
    # testsim.acquire data (time-domain simulation, Hann, H1): the error models' path is
    # not the data's. Laplace at the mode. Main at 1c48ed9: worse than the DSM on 12 of
    # these 16 (one of them flagged by the model check); with the "row" model alone 4;
    # with "leakage" 0 (2.2-15x better, the leakage model chosen on all 16, covering 79
    # of 96 elements against 58). The bound 2 leaves two datasets of margin.
    from realistic_suite import N_LINES, _acquire, config, lines, system_of

    worse = []
    for i in LOST:
        cfg = config(i)
        system = system_of(cfg)
        est = _acquire(system, cfg, cfg["seed"])
        sel = lines(system, est.freqs, N_LINES)
        f = est.freqs[sel]
        H = est.H[sel] / (2j * np.pi * f)[:, None, None] ** 2
        d = np.abs(dsm(H, f).C - system.C).max()
        g = np.random.default_rng(np.random.SeedSequence([2027, i, 1]).spawn(3)[0])
        r = bd.identify(H, f, noise=None, seed=g, method="laplace")
        if np.abs(r.mean("C") - system.C).max() > d:
            worse.append(i)
    assert len(worse) <= 2, worse
