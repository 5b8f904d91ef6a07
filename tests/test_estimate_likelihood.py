"""identify(FRFEstimate): the full error covariance, thinned lines, the Hann bias model."""

import dataclasses

import numpy as np
import pytest
from estimator_aware import band, neighbour_correlation, random_test, run_seed

import bayesdsm as bd
from bayesdsm._prepare import prepare
from bayesdsm.model import damping
from bayesdsm.model.forward import FRFModel, Misfit
from bayesdsm.model.layout import Layout
from bayesdsm.model.noise_model import Diagonal
from bayesdsm.posterior import estimate_likelihood as el
from bayesdsm.posterior.likelihood import FRFLikelihood
from bayesdsm.testsim import discrete_frf

LAYOUT = Layout(4, (("K", 1), ("M", 1), ("C", 1)), False)


def _truth(f):
    s = bd.seed_4dof()
    w = 2 * np.pi * f
    H = np.linalg.inv(s.K[None] - w[:, None, None] ** 2 * s.M + 1j * w[:, None, None] * s.C)
    return s, w, H, LAYOUT.pack({"K": s.K, "M": s.M, "C": s.C})


def _random_cov(rng, F, n):
    A = rng.standard_normal((F, n, n, n)) + 1j * rng.standard_normal((F, n, n, n))
    return 1e-12 * (A @ np.conj(np.swapaxes(A, -1, -2)) + 0.5 * np.eye(n))


def test_loglik_at_truth_is_the_analytic_complex_gaussian(rng):
    # log p = Σ_k Σ_o [−n log π − log det Σ_ko − e_koᴴ Σ_ko⁻¹ e_ko], by direct linear algebra.
    f = np.linspace(2.0, 60.0, 30)
    s, w, H, theta = _truth(f)
    cov = _random_cov(rng, f.size, 4)
    psd = damping.get("viscous").psd_lines(w)
    lik = el.EstimateLikelihood(H, w, cov, LAYOUT, psd)
    exact = -np.sum(4 * np.log(np.pi) + np.log(np.linalg.det(cov).real), axis=1)
    np.testing.assert_allclose(lik.pointwise(theta)[0], exact, rtol=1e-12)
    e = 1e-6 * (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape))
    lik = el.EstimateLikelihood(H + e, w, cov, LAYOUT, psd)
    quad = np.einsum("koj,koj->ko", np.conj(e), np.linalg.solve(cov, e[..., None])[..., 0]).real
    np.testing.assert_allclose(lik.pointwise(theta)[0], exact + quad.sum(axis=1) * -1, rtol=1e-10)


def test_matrix_t_is_the_closed_form_and_tends_to_the_gaussian(rng):
    # Errors E (n_out x n_in) with E[E_oj conj(E_pl)] = A_op B_jl and A estimated with ν
    # complex dof: the complex matrix-t, log p = log Γ̃_4(ν + 4) − log Γ̃_4(ν) − 16 log(πν)
    # − 4 log det A − 4 log det B − (ν + 4) log det(I + A⁻¹ E B⁻ᵀ Eᴴ/ν), by direct
    # linear algebra; ν → ∞ gives the Gaussian.
    from scipy.special import gammaln

    f = np.linspace(2.0, 60.0, 7)
    s, w, H, theta = _truth(f)

    def herm(n, scale):
        X = rng.standard_normal((f.size, n, n)) + 1j * rng.standard_normal((f.size, n, n))
        return scale * (X @ np.conj(np.swapaxes(X, -1, -2)) + n * np.eye(n))

    A, B = herm(4, 1e-12), herm(4, 1.0)
    cov = np.einsum("kop,kjl->kojpl", A, B)
    E = 1e-6 * (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape))
    psd = damping.get("viscous").psd_lines(w)
    nu = 6.5
    got = el.EstimateLikelihood(H + E, w, cov, LAYOUT, psd, dof=nu).pointwise(theta)[0]
    i = np.arange(4)
    c = np.sum(gammaln(nu + 4 - i) - gammaln(nu - i)) - 16 * np.log(np.pi * nu)
    Q = np.linalg.solve(A, E) @ np.linalg.solve(np.swapaxes(B, -1, -2), np.conj(np.swapaxes(E, -1, -2)))
    ref = c - 4 * np.linalg.slogdet(A)[1] - 4 * np.linalg.slogdet(B)[1]
    ref = ref - (nu + 4) * np.linalg.slogdet(np.eye(4) + Q / nu)[1]
    np.testing.assert_allclose(got, ref, rtol=1e-10)
    gauss = el.EstimateLikelihood(H + E, w, cov, LAYOUT, psd).pointwise(theta)[0]
    big = el.EstimateLikelihood(H + E, w, cov, LAYOUT, psd, dof=1e9).pointwise(theta)[0]
    np.testing.assert_allclose(big, gauss, rtol=1e-6)


def test_diagonal_covariance_reproduces_diagonal_whitening(rng):
    f = np.linspace(2.0, 60.0, 25)
    s, w, H, theta = _truth(f)
    H = H * (1 + 0.01 * (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)))
    sigma = 0.01 * np.abs(H) * (0.5 + rng.random(H.shape))
    cov = np.zeros((*H.shape, 4), dtype=complex)
    cov[..., np.arange(4), np.arange(4)] = sigma**2
    psd = damping.get("viscous").psd_lines(w)
    lik = el.EstimateLikelihood(H, w, cov, LAYOUT, psd)
    ref = Misfit(
        FRFModel(LAYOUT, w, elements="all"),
        H.reshape(f.size, 16),
        Diagonal(np.sqrt(2) / sigma.reshape(f.size, 16)),
    )
    sets = theta[None] * (1 + 1e-3 * rng.standard_normal((5, theta.size)))
    np.testing.assert_allclose(lik.residuals(sets), ref.residuals(sets), rtol=1e-9, atol=1e-9)
    (A, g), (A0, g0) = lik.normal_equations(theta), ref.normal_equations(theta)
    d = np.sqrt(np.diag(A0))
    np.testing.assert_allclose(A / np.outer(d, d), A0 / np.outer(d, d), rtol=0, atol=1e-10)
    np.testing.assert_allclose(g / d, g0 / d, rtol=0, atol=1e-10 * np.abs(g0 / d).max())
    # and the same log-likelihood as FRFLikelihood (its symmetric-pair reduction is exact here)
    np.testing.assert_allclose(
        lik.pointwise(sets), FRFLikelihood(H, w, sigma, LAYOUT, psd).pointwise(sets), rtol=1e-9
    )


def test_kernel_jacobian_matches_its_residuals(rng):
    f = np.arange(8, 240) * 0.25
    s, w, H, theta = _truth(f)
    cov = _random_cov(rng, f.size, 4)
    lik = el.EstimateLikelihood(
        H,
        w,
        cov,
        LAYOUT,
        damping.get("viscous").psd_lines(w),
        (*el.window_kernel("hann", 2048, 512.0), 4.0),
    )
    A, g = lik.normal_equations(theta)
    d = np.sqrt(np.diag(A))
    assert np.all(np.linalg.eigvalsh(A / np.outer(d, d)) > 0)
    # Jᵀr is half the gradient of ‖r‖²: checked by central differences along random
    # directions (the whitening makes ‖r‖² ~ 1e9 here: the noise-free H lacks the bias).
    for _ in range(3):
        v = 1e-6 * np.abs(theta) * rng.standard_normal(theta.size)
        rp, rm = lik.residuals(np.stack([theta + v, theta - v]))
        assert (rp @ rp - rm @ rm) / 4 == pytest.approx(g @ v, rel=1e-6)


def test_hann_pole_factors_equal_the_kernel_convolution():
    # Analytic truth: a long, fine trapezoid sum of |W(ν)|²/(j2π(f − ν) − λ) over ±40 lines.
    fs, N = 64.0, 128
    T, f = N / fs, np.arange(1, 30) * fs / N
    w = 2 * np.pi * f
    for zeta in (0.02, 0.1):
        wr = 2 * np.pi * 5.3
        lam = np.array([[-zeta * wr + 1j * wr * np.sqrt(1 - zeta**2), -zeta * wr - 1j * wr]])
        g = el.hann_pole_factors(lam, w, T)[0]
        nu, K = el.window_kernel("hann", N, fs, nfine=16, half_bins=40)
        gq = (K[None, :, None] / (1j * (w[:, None, None] - 2 * np.pi * nu[None, :, None]) - lam[0])).sum(
            1
        )
        assert np.max(np.abs(gq - g)) < 1e-7 * np.max(np.abs(g))


def test_bias_model_reduces_the_error_of_a_short_nperseg_estimate():
    # 512-sample segments at 512 Hz (1 Hz lines) against the first mode's half-power
    # bandwidth 2ζf_1 ≈ 0.7 Hz, 255 averages, 0.1 % noise: at the peaks the Hann bias is
    # larger than the random error. Measured (seed 1): median |Ĥ − H|/σ at the peaks 1.51
    # for the plain model and 0.74 for the kernel model (0.83 expected of a correct model
    # and σ); absolute errors 0.101 and 0.043.
    system = bd.seed_4dof()
    est = band(random_test(1, K=255, noise=0.001, nperseg=512)[0], 2.0, 120.0)
    f = est.freqs
    H = discrete_frf(system, f, 4096.0, output="acceleration")
    from bayesdsm.modal.decomposition import pole_residue

    pr = pole_residue(system.M[None], system.K[None], system.C[None])
    g = el.hann_pole_factors(pr.poles, 2 * np.pi * f, est.nperseg / est.fs)[0]
    R = (pr.left[0][:, :, None] * pr.right[0][:, None, :]).reshape(8, 16)
    Hb = (g @ R).reshape(-1, 4, 4) * (2j * np.pi * f[:, None, None]) ** 2
    plain, biased = np.abs(est.H - H) / est.std(), np.abs(est.H - Hb) / est.std()
    peak = np.abs(H).max(axis=(1, 2)) > 0.3 * np.abs(H).max()
    assert peak.sum() >= 20  # 33 lines x 16 elements
    assert np.median(biased[peak]) < 0.6 * np.median(plain[peak])
    assert np.median(biased[peak]) < 1.0 < np.median(plain[peak])


def test_neighbouring_lines_correlate_as_the_window_predicts():
    # Hann: ρ_1 ≈ (2/3)² = 0.44 (both the force and the noise bins), ρ_2 ≈ (1/6)² = 0.03.
    # Measured on ~700 element-line pairs far from the resonances: sd of a correlation
    # estimate ~ 1/√(N/3); bounds ±0.12 are about 4 sd.
    est, _ = random_test(5, K=16, overlap=0.0, noise=0.01)
    est = band(est)
    rho = neighbour_correlation(est, bd.seed_4dof())
    pred = el.line_correlation("hann", "hann", est.nperseg, est.fs, [1, 2]).real
    assert pred == pytest.approx([4 / 9, 1 / 36], rel=1e-3)
    assert abs(rho[1] - pred[0]) < 0.12
    assert abs(rho[2]) < 0.12
    assert el.line_step(est) == 2  # thinned to every 2nd line: |ρ_2| <= 0.05
    rect = dataclasses.replace(est, window_force="rect", window_response="rect")
    assert el.line_step(rect) == 1
    # an estimate already kept on every 2nd line is not thinned again (lags 2, 4, … bins)
    assert el.line_step(_lines(est, slice(None, None, 2))) == 1


def _lines(est, sel):
    """The estimate on the lines ``sel``."""
    fields = ("freqs", "H", "coherence", "Gxx", "Gyx", "Gyy")
    return dataclasses.replace(est, **{k: getattr(est, k)[sel] for k in fields})


def test_outputs_errors_correlate_and_the_full_covariance_whitens_them():
    # The demo's random test (acquire: time domain, 8x decimated, 0.1 % sensor noise,
    # 31 averages): the leaked transient is one structural response seen by every
    # sensor, so near the resonances the H1 errors of different rows correlate. Whitened
    # about the kernel-smoothed truth, the rows' errors correlate by 0.82 (mean |ρ| over
    # the 6 row pairs, top 10 % of |H|, 12 seeds) when each row is whitened alone, and
    # by 0.02 with error_covariance. One seed: ~190 complex products per pair, sd of a
    # correlation ~0.07; bounds 0.5 and 0.25 are > 3 sd from both measured values.
    from bayesdsm.pipeline.demo import acquired_data

    d = acquired_data(1e-3, 3)
    est, system = d["estimate"], d["system"]
    w = 2 * np.pi * est.freqs
    Hr = est.H / ((1j * w) ** 2)[:, None, None]
    psd = damping.get("viscous").psd_lines(w)
    theta = LAYOUT.pack({"K": system.K, "M": system.M, "C": system.C})
    top = np.abs(d["H_true"]).max(axis=(1, 2)) >= np.quantile(np.abs(d["H_true"]).max(axis=(1, 2)), 0.9)
    corr = {}
    for name, cov in (("rows", est.row_covariance()), ("full", el.error_covariance(est))):
        cov = cov / (w**4).reshape(-1, *([1] * (cov.ndim - 1)))
        lik = el.EstimateLikelihood(Hr, w, cov, LAYOUT, psd, el.bias_kernel(est))
        e = lik.whitened(LAYOUT.unpack(theta[None]))[0].reshape(-1, 4, 4)[top]
        v = np.mean(np.abs(e) ** 2)
        pairs = [(o, q) for o in range(4) for q in range(o + 1, 4)]
        corr[name] = np.mean([abs(np.mean(e[:, o] * np.conj(e[:, q]))) / v for o, q in pairs])
    assert corr["rows"] > 0.5, corr
    assert corr["full"] < 0.25, corr


# --- prepare and identify -----------------------------------------------------------------
@pytest.fixture(scope="module")
def small_est():
    est, _ = random_test(2, K=16, overlap=0.5, noise=0.01, nperseg=1024)
    return band(est)


def test_prepare_converts_the_row_covariance_to_receptance(small_est):
    meas = prepare(small_est, None)
    assert meas.kind == "accelerance" and meas.line_step == 2 and meas.kernel is not None
    w = 2 * np.pi * small_est.freqs[::2]
    np.testing.assert_allclose(meas.freqs, small_est.freqs[::2])
    full = el.error_covariance(small_est)[::2]
    np.testing.assert_allclose(meas.row_cov, full / w[:, None, None, None, None] ** 4)
    # its blocks o = p are FRFEstimate.row_covariance (the rows' own statistics)
    rows = np.einsum("kojol->kojl", full)
    np.testing.assert_allclose(rows, small_est.row_covariance()[::2], rtol=1e-10)
    np.testing.assert_allclose(meas.noise_std, small_est.std()[::2] / w[:, None, None] ** 2)
    assert meas.row_dof == pytest.approx(small_est.n_effective - 4)
    np.testing.assert_allclose(meas.receptance, small_est.H[::2] / (1j * w[:, None, None]) ** 2)
    assert "FRFEstimate" in meas.describe_noise()
    # a kind given explicitly overrides the estimate's (the default counts as not given)
    mob = prepare(small_est, None, kind="mobility", nonsingular=False)
    np.testing.assert_allclose(mob.row_cov, full / w[:, None, None, None, None] ** 2)


def test_bad_estimate_input(small_est):
    h2 = dataclasses.replace(small_est, method="H2")
    with pytest.raises(ValueError, match="H2"):
        bd.identify(h2, None)
    with pytest.raises(ValueError, match="noise"):
        bd.identify(small_est, None, noise=0.01)
    with pytest.raises(ValueError, match="freqs"):
        bd.identify(small_est, small_est.freqs[:-1])


def test_docstrings_say_where_the_gaussian_is_an_approximation():
    # With few averages (n_eff − n_in small) the H1 errors are F-type, heavy-tailed.
    for doc in (el.__doc__, el.EstimateLikelihood.__doc__ + el.__doc__):
        assert "approximation" in doc and "n_eff − n_in" in doc


def test_few_averages_errors_are_heavier_tailed_than_gaussian():
    # n_eff − n_in = 4 (8 averages, 4 inputs): |e|²/σ² is ~F(2, 2d)-distributed, whose
    # 99th percentile (7.0 for d = 4) exceeds the Gaussian's Exp(1) value ln 100 = 4.6.
    # Pooled over ~1600 values far from the resonances the 99th percentile has sd ~0.8.
    est, _ = random_test(6, K=8, overlap=0.0, noise=0.01)
    est = band(est)
    system = bd.seed_4dof()
    fn = np.sqrt(np.linalg.eigvals(np.linalg.solve(system.M, system.K)).real) / (2 * np.pi)
    far = np.min(np.abs(est.freqs[:, None] - fn) / (0.02 * fn), axis=1) > 8
    e2 = (np.abs(est.H - discrete_frf(system, est.freqs, 4096.0, output="acceleration")) / est.std())[
        far
    ] ** 2
    assert np.quantile(e2, 0.99) > np.log(100) + 0.5


def test_identify_estimate_one_seed_beats_dsm_and_covers():
    # One simulated test (K = 31, 50 % overlap, 1 % noise, 0.25 Hz lines): identify(est)
    # beats the DSM regression on the same lines; its 90 % intervals cover >= 6 of the 10
    # upper-triangle elements (P(X <= 5 | n=10, p=0.9) = 0.0016). The comparison with the
    # oracle (16 extra simulations) is the slow test.
    out = run_seed(0, variants=("est",))
    assert out["est"]["err"] < out["dsm"]["err"], out
    assert out["est"]["covered"] >= 6, out


@pytest.mark.slow
def test_identify_estimate_over_seeds_within_1p2_of_the_oracle():
    # Measured (studies/estimator_aware.py, seeds 0-9): median max|dC| 0.0799 for
    # identify(est), 0.0868 for the oracle (ratio 0.92), 1.10 for the DSM regression;
    # 90 of 100 intervals covered (oracle 89). Bounds: 100 intervals at 0.9 have sd 3,
    # so 80-98 is > 3 sd on either side.
    rows = [run_seed(s, variants=("est", "oracle")) for s in range(10)]
    ratio = np.median([r["est"]["err"] for r in rows]) / np.median([r["oracle"]["err"] for r in rows])
    assert ratio <= 1.2, ratio
    assert all(r["est"]["err"] < r["dsm"]["err"] for r in rows)
    covered = sum(r["est"]["covered"] for r in rows)
    assert 80 <= covered <= 98, covered


@pytest.mark.slow
def test_bias_model_gain_on_c_with_short_segments():
    # 512-sample segments (1 Hz lines, ~0.7 lines per half-power bandwidth at the first
    # mode), 255 averages, 0.1 % noise. Measured over seeds 0-4: median max|dC| 0.080 with
    # the kernel, 0.595 without (7.4x), DSM 0.339; covered 46/50 against 17/50.
    rows = [run_seed(s, nperseg=512, K=255, noise=0.001, variants=("est", "nobias")) for s in range(5)]
    est = np.median([r["est"]["err"] for r in rows])
    assert est < 0.5 * np.median([r["nobias"]["err"] for r in rows])
    assert est < np.median([r["dsm"]["err"] for r in rows])
    # 50 intervals at 0.9: sd 2.1; >= 39 is > 2.9 sd below the expected 45
    assert sum(r["est"]["covered"] for r in rows) >= 39


@pytest.mark.slow
def test_free_free_estimate_mode_is_not_a_far_start_for_a_slightly_infeasible_one():
    # The realistic suite's dataset 4 (free-free 3-dof chain, burst random, 8 averages,
    # 0.25 % sensor noise): noise pulls the DSM start's mode slightly off the PSD cone
    # (rigid-body damping ~0); frf_fit compared the starts before projecting it and
    # kept the feasible modal start's mode, max|ΔC| 4e8 N s/m. Projected first:
    # 0.025 N s/m (DSM regression 0.14); 0.5 N s/m leaves a factor 20 either way.
    from realistic_suite import _acquire, config, lines, system_of

    cfg = config(4)
    system = system_of(cfg)
    est = _acquire(system, cfg, cfg["seed"])
    sub = est.select(lines(system, est.freqs, 120))
    C = bd.identify(sub, seed=1, method="laplace").mean("C")
    assert np.abs(C - system.C).max() < 0.5
