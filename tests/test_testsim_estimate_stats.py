"""FRFEstimate's recorded processing, Welch's n_effective and the H1 error statistics."""

import dataclasses

import numpy as np
import pytest
import scipy.signal as ss

import bayesdsm as bd
from bayesdsm.testsim import acquire, true_frf
from bayesdsm.testsim.windows import effective_averages


# --- n_effective ------------------------------------------------------------------------------
def test_effective_averages_rect_no_overlap_is_exact():
    for K in (1, 2, 7, 40):
        assert effective_averages((np.ones(64), np.ones(64)), 64, K) == K
        assert effective_averages((np.ones(64),), 64, K, n_blocks=3) == 3 * K


def test_effective_averages_hann_half_overlap_analytic():
    # Periodic Hann: Σ w[n] w[n+N/2] / Σ w² = (N/16)/(3N/8) = 1/6 exactly (Harris's
    # "overlap correlation" 16.7 %); a PSD product correlates with its square, so
    # Welch's ρ(1) = 1/36 and n_eff = K/(1 + 2(1 − 1/K)/36) → K/1.056, not K/1.33.
    w = ss.get_window("hann", 256)
    c1 = np.sum(w[:128] * w[128:]) / np.sum(w**2)
    assert c1 == pytest.approx(1 / 6, rel=1e-12)
    for K in (2, 31, 1000):
        expected = K / (1 + 2 * (1 - 1 / K) / 36)
        assert effective_averages((w, w), 128, K) == pytest.approx(expected, rel=1e-12)


def test_effective_averages_matches_welch_variance(rng):
    # Truth by simulation: for white Gaussian noise the averaged periodogram has
    # Var/E² = 1/n_eff on every interior line; 3000 realisations × 30 lines pooled give
    # the ratio to ~1 % (sd of a variance estimate from ~9e4 near-independent values).
    n_seg, K, step = 64, 12, 16  # 75 % overlap: adjacent, 2nd and 3rd neighbours overlap
    x = rng.standard_normal((3000, n_seg + (K - 1) * step))
    _, p = ss.welch(x, nperseg=n_seg, noverlap=n_seg - step, window="hann", axis=-1)
    p = p[:, 1:-1]
    ratio = np.mean(p.var(axis=0) / p.mean(axis=0) ** 2)
    w = ss.get_window("hann", n_seg)
    n_eff = effective_averages((w, w), step, K)
    assert n_eff < 0.8 * K  # overlap matters here
    assert 1 / ratio == pytest.approx(n_eff, rel=0.05)


# --- recorded processing ----------------------------------------------------------------------
def test_estimate_records_processing(rng):
    x = rng.standard_normal((2, 1024, 2))
    y = x @ np.array([[1.0, 0.5], [0.0, 2.0]]) + 0.01 * rng.standard_normal((2, 1024, 2))
    est = bd.estimate_frf(x, y, 200.0, nperseg=256, overlap=0.5, kind="accelerance")
    assert (est.fs, est.nperseg, est.overlap, est.kind, est.cyclic) == (
        200.0,
        256,
        0.5,
        "accelerance",
        1,
    )
    assert est.window_force == est.window_response == "hann"
    assert est.n_averages == 2 * 7
    w = ss.get_window("hann", 256)
    assert est.n_effective == pytest.approx(effective_averages((w, w), 128, 7, 2))
    np.testing.assert_allclose(est.freqs, np.arange(1, 129) * 200.0 / 256)
    assert bd.estimate_frf(x, y, 200.0).kind == "receptance"  # default as before
    pair = bd.estimate_frf(x, y, 200.0, window=(("force", 0.1), ("exponential", 0.5)))
    assert pair.window_force == ("force", 0.1)
    assert pair.window_parameters == {"force": 0.1, "response": 0.5}
    rect = bd.estimate_frf(x, y, 200.0, window="rect", nperseg=128, overlap=0.0)
    assert rect.n_effective == rect.n_averages == 16
    with pytest.raises(ValueError, match="kind"):
        bd.estimate_frf(x, y, 200.0, kind="displacement")


def test_std_is_row_covariance_diagonal_and_h1_only(rng):
    x = rng.standard_normal((1, 4096, 2))
    y = x @ np.array([[1.0, 0.5, 0.2], [0.0, 2.0, 1.0]]) + 0.1 * rng.standard_normal((1, 4096, 3))
    est = bd.estimate_frf(x, y, 100.0, nperseg=256)
    cov = est.row_covariance()
    assert cov.shape == (est.freqs.size, 3, 2, 2)
    np.testing.assert_allclose(cov, np.conj(np.swapaxes(cov, -1, -2)), rtol=1e-12, atol=0)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    np.testing.assert_allclose(est.std() ** 2, np.einsum("koii->koi", cov).real, rtol=1e-12)
    d = est.n_effective
    np.testing.assert_allclose(est.std(corrected=False) ** 2, est.std() ** 2 * (d - 2) / d)
    for method in ("H2", "Hv"):
        other = bd.estimate_frf(x, y, 100.0, nperseg=256, method=method)
        with pytest.raises(ValueError, match="H1"):
            other.std()
        with pytest.raises(ValueError, match="H1"):
            other.row_covariance()


# --- H1 σ against errors of a simulated MIMO random test -------------------------------------
FS, Q, NPERSEG = 512.0, 8, 2048  # analysis rate, oversampling, 0.25 Hz lines


def _random_test(seed, K, overlap, noise=0.01):
    """Seed 4-dof chain, 4 uncorrelated band-limited forces, accelerations + output noise.

    ``testsim.acquire``: simulated at Q·FS and decimated by SciPy's zero-phase FIR on
    force and response alike (a DAQ's anti-alias filter), the transient of the first
    segment's length discarded; output noise is white, ``noise`` × each channel's RMS,
    added after decimation.
    """
    system = bd.seed_4dof()
    est = acquire(
        system,
        test="random",
        fs=FS,
        nperseg=NPERSEG,
        n_averages=K,
        overlap=overlap,
        band=(1.0, 200.0),
        output_noise=noise,
        oversample=Q,
        seed=seed,
    )
    # Lines 2–120 Hz, more than 5ζf_r (2.5 half-power bandwidths) from every natural
    # frequency f_r: nearer the peaks the Hann kernel's bias (0.25 Hz lines against a
    # 0.7 Hz bandwidth at the first mode) is not small against σ. The undamped natural
    # frequencies are the truth of the system (ζ = 0.02 for every mode).
    fn = np.sqrt(np.linalg.eigvals(np.linalg.solve(system.M, system.K)).real) / (2 * np.pi)
    f = est.freqs
    far = np.min(np.abs(f[:, None] - fn) / (0.02 * fn), axis=1) > 5
    sel = (f > 2) & (f < 120) & far
    # Truth: System.frf (testsim.true_frf). The FIR filter acts identically on both
    # channels and cancels in H on lines far below its passband edge (~0.8 × 256 Hz);
    # acquire compensates the simulator's first-order hold, which would otherwise leave
    # the sampled FRF 8e-4 (median) off System.frf at Q·FS.
    H_true = true_frf(system, est)[sel]
    return est, np.abs(est.H[sel] - H_true) / est.std()[sel]


def _median_band(r, d):
    """Band for the pooled median of |e|/σ.

    Centre: σ is estimated from ``d = n_eff − n_in`` complex degrees of freedom, so
    ``|e|²/σ²`` ~ F(2, 2d) and its median is ``d(2^{1/d} − 1)`` (→ ln 2 as d → ∞).
    Width: the median of N iid values has sd 1/(2 p(m) √N); for R with R² ~ Exp(1)
    the density at the median is p(m) = 2m e^{−m²} ≈ 0.83. Hann correlates adjacent
    lines' errors (amplitude 2/3) and the lines two apart (1/6), so count N/3
    independent values. ±4 sd: a false failure has probability ~6e-5.
    """
    centre = np.sqrt(d * (2 ** (1 / d) - 1))
    sd = 1 / (2 * 0.83 * np.sqrt(r.size / 3))
    return centre - 4 * sd, centre + 4 * sd


@pytest.mark.parametrize(("K", "overlap"), [(16, 0.0), (31, 0.5)])
def test_h1_std_describes_errors_of_a_decimated_random_test(K, overlap):
    est, r = _random_test(seed=3, K=K, overlap=overlap)
    assert est.n_averages == K
    lo, hi = _median_band(r, est.n_effective - 4)
    assert lo < np.median(r) < hi, (np.median(r), lo, hi)


def test_textbook_h1_std_is_low_with_few_averages():
    # 16 averages of 4 inputs: the textbook σ (d = n_d) is low by √(12/16); the
    # pooled median of |e|/σ then lies above the corrected band.
    est, r = _random_test(seed=4, K=16, overlap=0.0)
    r_textbook = r * np.sqrt(est.n_effective / (est.n_effective - 4))
    assert np.median(r_textbook) > _median_band(r, est.n_effective - 4)[1]


_FIRST_ORDER = (
    "first-order overlap model: pooled over 10 seeds the median |e|/σ was 0.817 with 50 % "
    "overlap (band 0.819–0.858) and 0.703 with 75 % overlap and n_eff 8 (σ ~20 % high)"
)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("K", "overlap"),
    [
        (8, 0.0),
        (16, 0.0),
        pytest.param(31, 0.5, marks=pytest.mark.xfail(reason=_FIRST_ORDER, strict=False)),
        pytest.param(15, 0.75, marks=pytest.mark.xfail(reason=_FIRST_ORDER, strict=True)),
    ],
)
def test_h1_std_describes_errors_pooled_over_seeds(K, overlap):
    runs = [_random_test(seed=s, K=K, overlap=overlap) for s in range(10, 20)]
    r = np.concatenate([run[1].ravel() for run in runs])
    lo, hi = _median_band(r, runs[0][0].n_effective - 4)
    assert lo < np.median(r) < hi, (np.median(r), lo, hi)


# --- bad input (issue 12, item 8) -------------------------------------------------------------
@pytest.fixture(scope="module")
def good():
    rng = np.random.default_rng(2)
    x = rng.standard_normal((1, 1024, 2))
    y = x @ np.array([[1.0, 0.5, 0.2], [0.0, 2.0, 1.0]]) + 0.1 * rng.standard_normal((1, 1024, 3))
    return bd.estimate_frf(x, y, 100.0, nperseg=128)


def _fields(est):
    return {f.name: getattr(est, f.name) for f in dataclasses.fields(est)}


def test_hand_built_copy_is_accepted(good):
    again = bd.FRFEstimate(**_fields(good))
    np.testing.assert_array_equal(again.std(), good.std())
    minimal = {k: v for k, v in _fields(good).items() if k in _REQUIRED}
    assert bd.FRFEstimate(**minimal).n_effective == good.n_averages


_REQUIRED = ("freqs", "H", "coherence", "Gxx", "Gyx", "Gyy", "method", "n_averages")


@pytest.mark.parametrize(
    ("field", "bad"),
    [
        ("coherence must have shape .* to match H", lambda e: e.H[:, :2]),
        ("H", lambda e: e.H[0]),
        ("freqs", lambda e: e.freqs[:-1]),
        ("freqs", lambda e: e.freqs[::-1]),
        ("H", lambda e: np.where(np.arange(e.H.size).reshape(e.H.shape) == 5, np.nan, e.H)),
        ("coherence", lambda e: e.coherence[:, :2]),
        (
            "coherence",
            lambda e: np.where(
                np.arange(e.coherence.size).reshape(e.coherence.shape) == 3, np.inf, e.coherence
            ),
        ),
        ("coherence", lambda e: e.coherence + 0.01),
        ("coherence", lambda e: e.coherence - 1.5),
        ("Gxx", lambda e: e.Gxx[:, :1]),
        ("Gyx", lambda e: e.Gyx[:, :, :1]),
        ("Gyy", lambda e: e.Gyy[:-1]),
        ("n_averages", lambda e: 0),
        ("n_averages", lambda e: -3),
        ("n_averages", lambda e: 2.5),
        ("n_effective", lambda e: 0.0),
        ("n_effective", lambda e: e.n_averages + 1.0),
        ("fs", lambda e: 0.0),
        ("fs", lambda e: e.fs * 1.01),
        ("nperseg", lambda e: e.nperseg + 1),
        ("nperseg", lambda e: 0),
        ("overlap", lambda e: 1.0),
        ("method", lambda e: "H3"),
        ("kind", lambda e: "strain"),
        ("window_force", lambda e: "kaiser"),
        ("window_response", lambda e: ("exponential", -1.0)),
    ],
)
def test_bad_estimate_raises_naming_the_field(good, field, bad):
    kw = _fields(good)
    kw[field.split()[-1] if " " in field else field] = bad(good)
    with pytest.raises(ValueError, match=field):
        bd.FRFEstimate(**kw)


def test_coherence_round_off_is_accepted(good):
    kw = _fields(good)
    kw["coherence"] = np.minimum(good.coherence + 1e-12, 1 + 1e-12)
    bd.FRFEstimate(**kw)


def test_band_subset_of_the_grid_is_accepted(good):
    keep = slice(3, 20)
    kw = _fields(good)
    for name in ("freqs", "H", "coherence", "Gxx", "Gyx", "Gyy"):
        kw[name] = kw[name][keep]
    assert bd.FRFEstimate(**kw).freqs.size == 17
