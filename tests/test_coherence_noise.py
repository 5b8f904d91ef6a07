"""identify(FRFData) with coherence and averages: H1 error variances from the coherence.

The variance ``σ²_oj = (1 − γ²_o)/γ²_o · ‖H_o‖² / n_d`` is exact for uncorrelated
references of equal spectra (``G_xx = g I``); it is checked against spectra built by
hand, and against the full H1 statistics of a time-domain random test.
"""

import warnings

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm._coherence_noise import COHERENCE_CEILING, coherence_variance
from bayesdsm._prepare import prepare
from bayesdsm.io.records import FRFData
from bayesdsm.systems import random_system
from bayesdsm.testsim import acquire

POINTS = ("1:+Z", "2:+Z", "3:+Z")


def _data(est, *, reciprocal=None, coherence=True) -> FRFData:
    n = est.H.shape[1]
    rec = np.zeros((n, n), bool) if reciprocal is None else reciprocal
    return FRFData(
        est.H,
        est.freqs,
        est.kind,
        POINTS[:n],
        POINTS[:n],
        rec,
        coherence=est.coherence if coherence else None,
        n_averages=int(round(est.n_effective)),
    )


def test_variance_is_exact_for_equal_uncorrelated_references(rng):
    # spectra built by hand: G_xx = g I, G_yy,oo = g‖H_o‖² + G_vv,o, γ² = 1 − G_vv/G_yy;
    # the H1 variance G_vv,o [G_xx⁻¹]_jj / n_d = G_vv,o / (g n_d) must come back exactly
    n_f, n_o, n_i, g, n_d = 7, 3, 2, 2.5, 12
    H = rng.standard_normal((n_f, n_o, n_i)) + 1j * rng.standard_normal((n_f, n_o, n_i))
    gvv = rng.uniform(0.01, 3.0, (n_f, n_o))
    gyy = g * np.sum(np.abs(H) ** 2, axis=2) + gvv
    coh = 1.0 - gvv / gyy
    var = coherence_variance(H, coh, n_d)
    expected = np.broadcast_to((gvv / (g * n_d))[:, :, None], H.shape)
    np.testing.assert_allclose(var, expected, rtol=1e-12)
    # one reference: the textbook SISO variance (1 − γ²)|H|²/(γ² n_d)
    siso = coherence_variance(H[:, :, :1], coh, n_d)
    np.testing.assert_allclose(siso[..., 0], (1 - coh) * np.abs(H[:, :, 0]) ** 2 / (coh * n_d))


def test_variance_refuses_zero_coherence_and_caps_rounded_ones():
    H = np.ones((2, 1, 1), complex)
    with pytest.raises(ValueError, match="coherence is 0 at line 1"):
        coherence_variance(H, np.array([[0.5], [0.0]]), 4)
    var = coherence_variance(H, np.ones((2, 1)), 4)  # exported as exactly 1.0
    assert np.all(var > 0)
    np.testing.assert_allclose(var, (1 - COHERENCE_CEILING) / COHERENCE_CEILING / 4)


@pytest.fixture(scope="module")
def random_test():
    M, K = bd.chain([1.0, 1.0, 1.0], [1e5, 1e5, 1e5])
    system = bd.System(M, K, bd.modal_damping(M, K, 0.02))
    est = acquire(system, test="random", n_averages=24, output_noise=3e-3, seed=3)
    return system, est.band(10.0, 110.0)


def test_variance_agrees_with_the_h1_statistics_of_a_random_test(random_test):
    # acquire's forces are uncorrelated and of equal level: the estimated G_xx is g I up
    # to its own sampling error (off-diagonal coherence ~ 1/n_d, 24 segments at 50 %
    # overlap), so the coherence reading must match the full H1 std line by line within
    # that: median ratio within 10 %, 90 % of the elements within a factor 1.5
    _, est = random_test
    n_in = est.H.shape[2]
    var = coherence_variance(est.H, est.coherence, est.n_effective - n_in)
    ratio = np.sqrt(var) / est.std()
    assert abs(np.median(ratio) - 1.0) < 0.10
    assert np.quantile(np.abs(np.log(ratio)), 0.9) < np.log(1.5)


def test_prepare_reads_the_coherence_only_where_it_applies(random_test):
    _, est = random_test
    meas = prepare(_data(est), coherence=True)
    assert meas.row_cov is not None and "coherence" in meas.cov_source
    n = est.H.shape[1]
    # diagonal: no element's error correlated with another's (the spectra are not known)
    flat = meas.row_cov.reshape(est.freqs.size, n * n, n * n)
    assert np.all(flat[:, ~np.eye(n * n, dtype=bool)] == 0)
    # not asked for, without coherence, or with an element filled by reciprocity (the
    # row's coherence is of another test there): no covariance, as for plain H
    rec = np.zeros((n, n), bool)
    rec[0, 1] = True
    for meas in (
        prepare(_data(est)),
        prepare(_data(est, coherence=False), coherence=True),
        prepare(_data(est, reciprocal=rec), coherence=True),
        prepare(_data(est), noise=0.01, coherence=True),
    ):
        assert meas.row_cov is None and meas.cov_source == ""


def test_identify_uses_the_coherence_and_a_forced_model_overrides_it(random_test):
    _, est = random_test
    data = _data(est.select(slice(None, None, 6)))
    fast = {"max_steps": 300, "min_ess": 10, "n_ensembles": 2}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.ConvergenceWarning)
        r = bd.identify(data, seed=0, **fast)
        forced = bd.identify(data, noise="relative", seed=0, **fast)
    assert r.noise_model == "estimate" and "coherence" in r.noise_model_reason
    assert forced.noise_model == "relative"


def _random_dataset(seed: int):
    """A random 3-dof system's MIMO random test (acquire), 0.5 f₁ to 1.3 f₃, ~120 lines."""
    system = random_system(3, seed)
    fn = np.sqrt(np.linalg.eigvals(np.linalg.solve(system.M, system.K)).real) / (2 * np.pi)
    est = acquire(system, test="random", n_averages=16, output_noise=3e-3, seed=seed)
    est = est.band(0.5 * fn.min(), min(1.3 * fn.max(), 180.0))
    return system, est.select(slice(None, None, max(1, est.freqs.size // 120)))


@pytest.fixture(scope="module")
def twenty_random_tests():
    """(posterior error, DSM error, covered elements, elements) of seeds 11-30."""
    fast = {"max_steps": 2000, "min_ess": 100}
    rows = []
    for seed in range(11, 31):
        system, est = _random_dataset(seed)
        dsm_err = np.max(np.abs(bd.dsm(est.H, est.freqs, kind=est.kind).C - system.C))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", bd.ConvergenceWarning)
            r = bd.identify(_data(est), seed=seed, **fast)
        lo, hi = r.interval("C")
        iu = np.triu_indices(system.C.shape[0])
        inside = (lo[iu] <= system.C[iu]) & (system.C[iu] <= hi[iu])
        rows.append((np.max(np.abs(r.mean("C") - system.C)), dsm_err, inside.sum(), inside.size))
    return rows


@pytest.mark.slow
def test_coherence_reading_beats_the_dsm_regression_on_every_random_test(twenty_random_tests):
    # twenty time-domain random tests (Hann, H1, 16 segments, unknown noise level): the
    # data's error is the estimator's, not the model's. identify(FRFData with coherence)
    # must be more accurate than the DSM regression (Eq. 4, same lines) on every one. Its
    # margin, on seeds 1-7 measured while building: error 0.14-0.64x the DSM's.
    for seed, (err, dsm_err, _, _) in zip(range(11, 31), twenty_random_tests, strict=True):
        assert err < dsm_err, f"seed {seed}: posterior {err:.3g} vs DSM {dsm_err:.3g} N s/m"


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="the coherence reading has no Hann-bias kernel and no cross-row covariance: "
    "pooled 90 % coverage 0.81 (97/120) on seeds 11-30, 0.79 (33/42) on seeds 1-7, "
    "against 0.98 (41/42) for identify(FRFEstimate) on seeds 1-7",
)
def test_coherence_reading_is_calibrated(twenty_random_tests):
    # 120 elements pooled: at a true coverage of 0.90 the count is Binomial(120, 0.9), sd
    # 0.027, so the band 0.85-0.95 leaves 1.8 sd either side
    covered = sum(r[2] for r in twenty_random_tests) / sum(r[3] for r in twenty_random_tests)
    assert 0.85 <= covered <= 0.95
