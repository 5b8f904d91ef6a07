"""Tests of the posterior predictive model check of ``identify`` (issue 14, item 1)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import bayesdsm
from bayesdsm.posterior import adequacy as adq

pytestmark = pytest.mark.filterwarnings("ignore::bayesdsm.ConvergenceWarning")

F = np.linspace(5.0, 120.0, 96)  # holds all four modes of the seed chain (17-95 Hz)
CHEAP = {"n_walkers": 48, "n_ensembles": 2, "max_steps": 100, "min_ess": 10, "max_draws": 20}


def _noisy(H: np.ndarray, sd: np.ndarray | float, seed: int) -> np.ndarray:
    g = np.random.default_rng(seed)
    return H + sd * (g.standard_normal(H.shape) + 1j * g.standard_normal(H.shape)) / np.sqrt(2)


def _inadequate(H, f=F, **kw) -> bayesdsm.Identification:
    with pytest.warns(bayesdsm.ModelInadequacyWarning) as rec:
        res = bayesdsm.identify(H, f, seed=1, **CHEAP, **kw)
    assert not res.adequate and res.adequacy.reasons
    assert all(r in str(rec[-1].message) for r in res.adequacy.reasons)
    return res


def _adequate(H, f=F, **kw) -> bayesdsm.Identification:
    with warnings.catch_warnings():
        warnings.simplefilter("error", bayesdsm.ModelInadequacyWarning)
        res = bayesdsm.identify(H, f, seed=1, **CHEAP, **kw)
    assert res.adequate and res.adequacy.reasons == ()
    return res


def test_warning_is_public():
    assert issubclass(bayesdsm.ModelInadequacyWarning, bayesdsm.BayesDSMWarning)
    assert "ModelInadequacyWarning" in bayesdsm.__all__


@pytest.mark.parametrize("k", [1, 2])
def test_measured_subset_of_a_chain_is_inadequate(k):
    # The k x k sub-block of the 4-dof receptance: no k-dof M, K, C explains it across
    # a band holding all four modes, so the fitted relative level is large.
    H = bayesdsm.seed_4dof().frf(F)[:, :k, :k]
    res = _inadequate(H)
    a = res.adequacy
    assert a.noise_level > adq.NOISE_MAX
    assert "noise level" in a.reasons[0] and "5-120 Hz" in a.reasons[0]
    assert "dofs" in a.reasons[0]
    assert res.summary().index.name.startswith("Model check: INADEQUATE")


def test_frequency_dependent_damping_is_inadequate():
    # L(w) = w^3/w0^2 C: the viscous model (L = wC) cannot follow it; noise 0.1 % given.
    s = bayesdsm.seed_4dof()
    w0 = 2 * np.pi * 50
    extra = bayesdsm.System(s.M, s.K, L_extra=lambda w: (w**3 / w0**2)[:, None, None] * s.C)
    H = extra.frf(F)
    res = _inadequate(_noisy(H, 1e-3 * np.abs(H), 0), noise=1e-3)
    a = res.adequacy
    assert (a.misfit / a.reference).max() > 100 * a.threshold
    assert any("misfit" in r and "model the effect" in r for r in a.reasons)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_correct_model_with_absolute_noise_is_adequate(seed):
    # Exact FRF plus complex noise of constant absolute std: off the relative error model
    # identify assumes with noise=None (cell ratios reach ~60 on the small far elements
    # near 120 Hz), but the residuals are noise, uncorrelated along frequency.
    H = bayesdsm.seed_4dof().frf(F)
    sd = 1e-4 * np.abs(H).max()
    Hn = _noisy(H, sd, seed)
    a = _adequate(Hn).adequacy
    # an absolute or smooth error model has no relative level to judge (rule a): None
    assert (a.noise_level is None or a.noise_level < adq.NOISE_MAX) and a.limiting_frequency is None
    # the same data with their std given: the misfit is chi-square, well under threshold
    b = _adequate(Hn, noise=np.full(H.shape, sd)).adequacy
    assert b.reference == 1.0 and b.misfit.max() < b.threshold
    assert abs(b.misfit.mean() - 1.0) < 0.15  # 1536 residuals, less the 40 parameters' share


def test_check_chi_square_false_alarm_rate():
    # With the true matrices and the true std, each cell's 2n mean|e|^2 is chi2_2n; the
    # Bonferroni quantile makes P(any cell above it) <= ALPHA = 1 % per data set: over 300
    # seeded data sets expect <= 3; 12 or more has probability < 1e-4 (binomial).
    s = bayesdsm.seed_4dof()
    H = s.frf(F)
    sd = np.full(H.shape, 1e-5 * np.abs(H).max())
    mats = {"K": s.K, "M": s.M, "C": s.C}
    n_cells = adq.N_BANDS * 16
    q = adq._chi2_ratio(adq.ALPHA / n_cells, F.size // adq.N_BANDS)
    over, means = 0, []
    for seed in range(300):
        a = adq.check(_noisy(H, sd, seed), F, sd, mats, "viscous", None, True)
        assert a.adequate
        over += int(a.misfit.max() > q)
        means.append(a.misfit.mean())
    assert over < 12
    assert abs(np.mean(means) - 1.0) < 4 / np.sqrt(300 * H.size)


def test_dsm_likelihood_non_psd_damping_is_inadequate():
    # True C with one negative eigenvalue (trace positive): the DSM likelihood's flat prior
    # returns it; the check names the non-passive damping.
    s = bayesdsm.seed_4dof()
    lam, V = np.linalg.eigh(s.C)
    lam[0] = -0.3 * lam[-1]
    C = V @ np.diag(lam) @ V.T
    w = 2 * np.pi * F[:, None, None]
    H = np.linalg.inv(s.K - w**2 * s.M + 1j * w * C)
    res = _inadequate(_noisy(H, 1e-3 * np.abs(H), 0), likelihood="dsm", noise=1e-3)
    assert np.linalg.eigvalsh(res.mean("C"))[0] < 0
    assert any("negative eigenvalue" in r for r in res.adequacy.reasons)


def test_dsm_likelihood_of_conjugated_data_is_net_negative():
    H = bayesdsm.seed_4dof().frf(F)
    # prepare's convention check sees the conjugation first; the model check must too
    with pytest.warns(bayesdsm.ConventionWarning):
        res = _inadequate(_noisy(H, 1e-3 * np.abs(H), 0).conj(), likelihood="dsm", noise=1e-3)
    assert np.trace(res.mean("C")) < 0
    assert any("net negative" in r and "conjugated" in r for r in res.adequacy.reasons)


def test_netcdf_roundtrip_keeps_the_check(tmp_path):
    H = bayesdsm.seed_4dof().frf(F)[:, :2, :2]
    res = _inadequate(H)
    back = bayesdsm.load(res.to_netcdf(tmp_path / "r.nc"))
    a, b = res.adequacy, back.adequacy
    assert back.adequate is False and b.reasons == a.reasons
    np.testing.assert_array_equal(b.misfit, a.misfit)
    np.testing.assert_array_equal(b.rho, a.rho)
    np.testing.assert_array_equal(b.bands, a.bands)
    assert b.noise_level == a.noise_level and b.limiting_frequency == a.limiting_frequency
    assert back.verdict == res.verdict and "adequate=False" in repr(back)


def test_range_noise_unknown_is_adequate_and_a_missed_effect_is_not():
    # Table 2(c)'s reading: complex noise of std 1 % of each element's largest |H|, so
    # σ/|H| is large (median ≈ 0.4) wherever |H| is small. With noise=None the absolute
    # model is chosen; its level is not a relative miss (the known-noise posterior of
    # the same data is adequate), so the correct model must pass. The same noise on data
    # with a frequency-dependent damping (L = ω³C/ω0², 50 % more at 61 Hz) must still
    # fail, on its structured misfit.
    s = bayesdsm.seed_4dof()
    H = s.frf(F)
    sd = bayesdsm.noise_std(H, 1e-2, reading="range")
    ok = _adequate(_noisy(H, sd, 3))
    assert ok.noise_model == "absolute" and ok.adequacy.noise_level is None
    w0 = 2 * np.pi * 50
    extra = bayesdsm.System(s.M, s.K, L_extra=lambda w: (w**3 / w0**2)[:, None, None] * s.C)
    He = extra.frf(F)
    bad = _inadequate(_noisy(He, bayesdsm.noise_std(He, 1e-3, reading="range"), 3))
    assert bad.noise_model == "absolute"
    assert any("misfit" in r and "fitted to these residuals" in r for r in bad.adequacy.reasons)
