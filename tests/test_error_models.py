"""Error models of H alone (issue 12 item 1): their likelihoods, their choice, the contract."""

from __future__ import annotations

import importlib
import warnings

import numpy as np
import pytest
from scipy import stats

import bayesdsm as bd
from bayesdsm.model import damping
from bayesdsm.model import error_models as em
from bayesdsm.model.layout import Layout
from bayesdsm.posterior.likelihood import ErrorModelLikelihood

ident_mod = importlib.import_module("bayesdsm.posterior.identify")
CHEAP = {"n_walkers": 64, "n_ensembles": 2, "max_steps": 200, "min_ess": 10, "max_draws": 50}


def _cnoise(sd, rng):
    return sd * (rng.standard_normal(sd.shape) + 1j * rng.standard_normal(sd.shape)) / np.sqrt(2)


# --- (i) log-likelihoods against scipy.stats --------------------------------------------------
def test_complex_normal_loglik_is_two_real_normals(rng):
    sd = rng.uniform(0.1, 3.0, 50)
    e = _cnoise(sd, rng)
    ref = stats.norm.logpdf(e.real, 0, sd / np.sqrt(2)) + stats.norm.logpdf(e.imag, 0, sd / np.sqrt(2))
    got = em.complex_normal_loglik(np.abs(e) ** 2, np.log(sd**2))
    np.testing.assert_allclose(got, ref, rtol=1e-12)


def _models(rng, F=20, n=3):
    A = rng.uniform(0.5, 2.0, (F, n, n))
    f = np.linspace(1.0, 50.0, F)
    return A, f, {name: em.make(name, A, f) for name in em.ERROR_MODELS}


def test_log_var_formulas(rng):
    A, f, mods = _models(rng)
    iu = np.triu_indices(3)
    np.testing.assert_allclose(mods["relative"].log_var(np.array([-3.0])), np.log((np.exp(-3) * A) ** 2))
    a = rng.uniform(-5, -1, 6)
    amat = np.zeros((3, 3))
    amat[iu] = a
    amat = amat + np.triu(amat, 1).T  # pair-shared
    np.testing.assert_allclose(mods["absolute"].log_var(a), np.broadcast_to(2 * amat, A.shape))
    b = rng.normal(size=(3, em.SMOOTH_DEGREE + 1))
    x = 2 * (np.log(f) - np.log(f[0])) / np.log(f[-1] / f[0]) - 1
    ls = np.polynomial.legendre.legval(x, b.T)  # (3, F): log σ_i(f)
    smooth = np.broadcast_to(2 * ls.T[:, :, None], A.shape)
    np.testing.assert_allclose(mods["smooth"].log_var(b.ravel()), smooth)
    ref = np.exp(smooth) + np.exp(-4.0) * A**2  # σ_i(f)² + r²|H|², r = e^-2
    got = mods["mixture"].log_var(np.append(b.ravel(), -2.0))
    np.testing.assert_allclose(got, np.log(ref), rtol=1e-12)


def test_jacobians_match_finite_differences(rng):
    _, _, mods = _models(rng)
    for name, m in mods.items():
        eta = 0.5 * (m.lo + m.hi) + rng.normal(0, 0.3, m.k)
        J = m.jac(eta)
        for i in range(m.k):
            d = np.zeros(m.k)
            d[i] = 1e-6
            fd = (m.log_var(eta + d) - m.log_var(eta - d)) / 2e-6
            np.testing.assert_allclose(J[..., i], fd, atol=1e-6, err_msg=name)


def test_fit_eta_closed_forms(rng):
    A, _, mods = _models(rng, F=400)
    e2 = rng.exponential(1.0, A.shape) * A**2 * 1e-4
    s = em.fit_eta(mods["relative"], e2)
    np.testing.assert_allclose(np.exp(2 * s[0]), np.mean(e2 / A**2), rtol=1e-6)
    a = em.fit_eta(mods["absolute"], e2)
    m = e2.mean(axis=0)
    np.testing.assert_allclose(np.exp(2 * a), (0.5 * (m + m.T))[np.triu_indices(3)], rtol=1e-5)


def test_error_model_likelihood_equals_scipy_at_the_truth(rng):
    system = bd.seed_4dof()
    f = np.linspace(2.0, 100.0, 30)
    H0 = system.frf(f)
    n = 4
    layout = Layout(n, (("K", 1), ("M", 1), ("C", 1)), False)
    theta = layout.pack({"K": system.K, "M": system.M, "C": system.C})
    for name in em.ERROR_MODELS:
        err = em.make(name, np.abs(H0), f)
        eta = np.clip(err.start(np.abs(H0) ** 2 * 1e-4), err.lo, err.hi)
        sd = err.sigma(eta)
        H = H0 + _cnoise(sd, rng)
        err = em.make(name, np.abs(H), f)  # |H| of the data, as identify uses it
        sd = err.sigma(eta)
        lik = ErrorModelLikelihood(
            H, 2 * np.pi * f, layout, damping.get("viscous").psd_lines(2 * np.pi * f), err, eta
        )
        e = H - H0
        ref = (
            stats.norm.logpdf(e.real, 0, sd / np.sqrt(2)) + stats.norm.logpdf(e.imag, 0, sd / np.sqrt(2))
        ).sum(axis=(1, 2))
        got = lik.pointwise(np.concatenate([theta, eta])[None])[0]
        np.testing.assert_allclose(got, ref, rtol=1e-9, err_msg=name)
        out = np.concatenate([theta, err.hi + 1.0])  # outside the prior's box
        assert np.all(lik.pointwise(out[None]) == -np.inf)


# --- (ii) the choice ------------------------------------------------------------------------
def _choose(H, f, full=False):
    """The error model identify(noise=None) would sample, without sampling."""
    from bayesdsm._linalg import inv
    from bayesdsm.dsm import fit_stiffness

    dm = damping.get("viscous")
    blocks = [("K", 1), ("M", 1), *dm.blocks(None)]
    layout = Layout(H.shape[-1], tuple(blocks), True)
    start = fit_stiffness(inv(H), f, "viscous", None)
    cand, reason = ident_mod._frf_candidate(
        H, f, 2 * np.pi * f, np.abs(H), layout, dm, start, blocks, False, None, 0.0,
        np.random.SeedSequence(3),
    )  # fmt: skip
    return cand if full else (cand.name, reason)


@pytest.mark.slow  # 20 identifications with every candidate error model: ~2 min
@pytest.mark.parametrize("reading", ["range", "line"])
def test_choice_recovers_the_noise_model_over_seeds(reading):
    # 4-dof, 120 lines 0.5-120 Hz, 1 % noise. The two models differ by hundreds of ELPD
    # units here (relative vs absolute: -5191 +- 817 at 240 lines), many SEs, so a wrong
    # choice over 10 seeds would mean the machinery is wrong, not bad luck: all 10 must
    # agree for "range" (absolute). For "line" (relative) the richer mixture nests it
    # and ties within max(2 SE, 4) go to the simpler model; a chance gain of the mixture
    # beyond 2 SE has probability <= 2.5 % per seed, so allow one miss in 10
    # (P(>= 2 misses) <= 2.6 %).
    system = bd.seed_4dof()
    f = np.linspace(0.5, 120.0, 120)
    H0 = system.frf(f)
    sd = bd.noise_std(H0, 0.01, reading=reading)
    want = {"range": "absolute", "line": "relative"}[reading]
    got = [_choose(H0 + _cnoise(sd, np.random.default_rng(seed)), f)[0] for seed in range(10)]
    hits = sum(g == want for g in got)
    # the chosen model's σ at its mode is the truth to within its estimation error
    H = H0 + _cnoise(sd, np.random.default_rng(0))
    cand = _choose(H, f, full=True)
    assert np.median(np.abs(np.log(cand.sigma / sd))) < 0.1
    assert hits >= (10 if reading == "range" else 9), got


# --- the contract: names, band, settings, FRFData, provenance -------------------------------
F30 = np.linspace(5.0, 110.0, 30)


def _run(H, f=F30, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.BayesDSMWarning)
        return bd.identify(H, f, seed=2, **CHEAP, **kw)


def test_noise_names_are_accepted_and_recorded(tmp_path):
    system = bd.seed_4dof()
    H0 = system.frf(F30)
    H = H0 + _cnoise(bd.noise_std(H0, 1e-3, reading="range"), np.random.default_rng(4))
    res = _run(H, noise="absolute")
    assert res.noise_model == "absolute" and "forced" in res.noise_model_reason
    assert res.idata["posterior"]["noise_params"].shape[-1] == 10  # one level per pair
    back = bd.load(res.to_netcdf(tmp_path / "r.nc"))
    assert back.noise_model == "absolute" and back.noise_model_reason == res.noise_model_reason
    assert _run(H, noise=1e-3).noise_model == "given"
    assert _run(H, noise="relative").noise_model == "relative"
    local = _run(H, noise="local")
    assert local.noise_model == "local" and "noise_params" not in local.var_names
    assert local.adequacy.noise_level is not None  # rule (a) reads its median σ/|H|
    for bad in ("0.01", "Absolute", "given"):
        with pytest.raises(TypeError, match="noise"):
            bd.identify(H, F30, noise=bad)
    with pytest.raises(ValueError, match="likelihood='frf'"):
        bd.identify(H, F30, noise="absolute", likelihood="dsm")


def test_noise_none_records_the_comparison():
    system = bd.seed_4dof()
    H0 = system.frf(F30)
    H = H0 + _cnoise(bd.noise_std(H0, 1e-2, reading="range"), np.random.default_rng(5))
    res = _run(H)
    reason = res.noise_model_reason
    assert res.noise_model in reason and "PSIS-LOO" in reason and "Pareto k" in reason
    for name in ("relative", "absolute", "smooth", "mixture", "local"):
        assert name in reason


def test_band_keeps_the_lines_inside():
    system = bd.seed_4dof()
    f = np.linspace(2.0, 150.0, 60)
    H = system.frf(f)
    res = _run(H, f, band=(5.0, 110.0), noise=1e-4)
    kept = res.idata["log_likelihood"]["freq"].values
    np.testing.assert_array_equal(kept, f[(f >= 5.0) & (f <= 110.0)])
    for bad in ((110.0, 5.0), (1.0,), "low", (np.nan, 3.0), (-1.0, 10.0)):
        with pytest.raises(ValueError, match="band"):
            bd.identify(H, f, band=bad)
    with pytest.raises(ValueError, match="band"):
        bd.identify(H, f, band=(300.0, 400.0))  # empty


def test_settings_remove_an_exponential_window():
    # H_w(jω) = H(jω + 1/τ) is the FRF of (M, C + 2M/τ, K + C/τ + M/τ²) exactly
    # (testsim.exponential_window): with the window given, the posterior is of C itself.
    from bayesdsm.testsim import exponential_window

    system = bd.seed_4dof()
    tau = 0.5
    Hw = exponential_window(system, tau).frf(F30)
    res = _run(Hw, settings={"exponential_window_tau_s": tau}, noise=1e-5)
    np.testing.assert_allclose(res.mean("C"), system.C, atol=1e-3 * np.abs(system.C).max())
    plain = _run(Hw, noise=1e-5)  # without it, C carries the window's 2M/τ
    np.testing.assert_allclose(plain.mean("C"), system.C + 2 * system.M / tau, atol=0.05)
    for bad, err in (({"tau": 1.0}, ValueError), ({"exponential_window_tau_s": -1}, ValueError)):
        with pytest.raises(err, match="settings"):
            bd.identify(Hw, F30, settings=bad)
    with pytest.raises(TypeError, match="settings"):
        bd.identify(Hw, F30, settings=[0.5])
    with pytest.raises(ValueError, match="settings"):
        bd.identify(Hw, F30, settings={"exponential_window_tau_s": tau}, model="structural")


def test_frfdata_needs_no_freqs():
    from bayesdsm.io import FRFData

    system = bd.seed_4dof()
    H = system.frf(F30)
    pts = [(k, "+Z") for k in range(1, 5)]
    data = FRFData(H, F30, "receptance", pts, pts, np.ones((4, 4), dtype=bool))
    res = _run(H=data, f=None, noise=1e-4)
    np.testing.assert_array_equal(res.idata["log_likelihood"]["freq"].values, F30)


# --- (iii) a time-domain H1 test --------------------------------------------------------------
@pytest.fixture(scope="module")
def h1_modes():
    """C error at the mode of each error model on one decimated MIMO random H1 test.

    Seed 4-dof, four random forces, simulated at 8 × 512 Hz and decimated by a
    zero-phase FIR (a DAQ's anti-alias filter), 1 % output noise on acceleration, Hann,
    H1, 16 averages of 2048 samples; 2-120 Hz every 2nd line, resonances included (the
    window's bias and leakage there are part of the error H alone carries). Oracle: the
    same fit given ``FRFEstimate.std()``, shown to describe these errors
    (tests/test_testsim_estimate_stats.py).
    """
    import scipy.signal as ss

    from bayesdsm._linalg import inv
    from bayesdsm.dsm import fit_stiffness
    from bayesdsm.posterior import noise_choice as nc
    from bayesdsm.testsim import random, simulate

    system = bd.seed_4dof()
    fs, q, nseg, K = 512.0, 8, 2048, 16
    rng = np.random.default_rng(11)
    u = random(nseg * K * q, fs * q, n_in=4, band=(1.0, 200.0), seed=rng)
    a = simulate(system, u, fs * q, output="acceleration")
    ud = ss.decimate(u, q, ftype="fir", zero_phase=True, axis=1)
    ad = ss.decimate(a, q, ftype="fir", zero_phase=True, axis=1)
    yd = ad + 0.01 * ad.std(axis=1, keepdims=True) * rng.standard_normal(ad.shape)
    est = bd.estimate_frf(ud, yd, fs, nperseg=nseg, overlap=0.0, kind="accelerance")
    sel = np.flatnonzero((est.freqs >= 2) & (est.freqs <= 120))[::2]
    f = est.freqs[sel]
    w = 2 * np.pi * f
    Hr = est.H[sel] / (1j * w[:, None, None]) ** 2
    sd = est.std()[sel] / w[:, None, None] ** 2
    dm = damping.get("viscous")
    blocks = [("K", 1), ("M", 1), *dm.blocks(None)]
    layout = Layout(4, tuple(blocks), True)
    base = Layout(4, layout.blocks, False)
    start = fit_stiffness(inv(Hr), f, "viscous", None)

    def cand(noise_known, sigma, forced, lay=layout):
        return ident_mod._frf_candidate(
            Hr, f, w, sigma, lay, dm, start, blocks, noise_known, forced, 0.0,
            np.random.SeedSequence(3),
        )  # fmt: skip

    def err(c):
        lay = c.lik.layout
        return float(np.abs(lay.unpack(c.theta_hat[: lay.n_par])["C"] - system.C).max())

    chosen, _ = cand(False, np.abs(Hr), None)
    rel, _ = cand(False, np.abs(Hr), "relative")
    local = nc.local_mode(Hr, f, w, base, dm, rel.theta_hat[: base.n_par])
    oracle, _ = cand(True, sd, None, base)
    return {
        "none": err(chosen),
        "chosen": chosen.name,
        "relative": err(rel),
        "local": err(local),
        "oracle": err(oracle),
        "dsm": float(np.abs(bd.dsm(Hr, f).C - system.C).max()),
    }


def test_h1_noise_none_beats_relative_and_dsm_and_nears_the_oracle(h1_modes):
    # The targets for noise=None on H alone: within 1.5 x the oracle, never worse
    # than the DSM regression; and better than the old relative model. Measured on three
    # 31-average MIMO sets (0.1 % noise, 237 lines, at the mode): chosen 'local' each
    # time, none/oracle 1.29, 1.23, 1.05; DSM 3.7-8 x worse; relative 2.6-10.7 x worse.
    # With the "leakage" model (rows correlated, bayesdsm.posterior.leakage) it is chosen
    # over "local" (hbias branch, 2026-12-21; see the assertion's message for the errors).
    r = h1_modes
    assert r["chosen"] == "leakage", r
    assert r["none"] < r["local"], r
    assert r["none"] <= 1.5 * r["oracle"], r
    assert r["none"] < r["dsm"] and r["none"] < r["relative"], r


def test_a_level_on_the_edge_of_its_prior_box_refuses_the_model():
    # exact data: every parametric level runs to the box's floor (1e-9 of the channel's
    # largest |H|), where the sampler cannot start walkers inside the box (measured on a
    # realistic-suite dataset: a smooth level at its ceiling, no walker placed in 25
    # tries). The model is refused, so the choice passes it over.
    from bayesdsm.posterior import noise_choice as nc

    S = bd.seed_4dof()
    f = np.linspace(5.0, 120.0, 96)
    dm = damping.get("viscous")
    lay = Layout(4, (("K", 1), ("M", 1), *dm.blocks(None)), False)
    theta0 = lay.pack({"K": S.K, "M": S.M, "C": S.C})
    for name in ("absolute", "smooth", "mixture"):
        with pytest.raises(ValueError, match="edge of their prior box"):
            nc.error_mode(S.frf(f), f, 2 * np.pi * f, lay, dm, name, theta0)
