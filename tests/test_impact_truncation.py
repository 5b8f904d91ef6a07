"""Impact estimates: record truncation, and the correlation of their lines.

An impact test's H1 (``testsim.acquire``: half-sine hit after a pre-trigger, force and
exponential windows ``e^{−t/τ}`` on both channels) differs from the windowed FRF
(``testsim.true_frf``) by three terms:

- **Record truncation**, exact per pole: after the hit (at ``t₀``) the windowed
  response is ``Σ_k R_k λ_k^p U(λ_k) e^{(λ_k − a)t}`` (``a = 1/τ``, ``λ_k`` the
  structure's poles, ``p`` the kind's power), so on the lines ``k/T`` the DFT of the
  record ``[0, T)`` loses ``Σ_k R_k λ_k^p e^{(λ_k − a)T} ρ_k(ω)/(s − λ_k)``,
  ``s = a + jω``, with ``ρ_k = U(λ_k − a)/U(jω) ≈ e^{−(λ_k − a − jω)t₀}`` for a short
  hit. On the realistic suite's settings (T = 4 s, τ = T/5) this term is 9e-15 of
  the peak (median of its 40 impact systems; max 5e-6): not its systematic error.
- **The force pulse**: it enters only through ``ρ_k``, i.e. through the truncation.
- **Sampling**: the suite's 1–1.3e-4 relative error at the first peak (2 datasets,
  noise-free) is aliasing through SciPy's decimation FIR (Hamming, 20q + 1 taps,
  −6 dB at Nyquist): unchanged at 16× oversampling (the filter scales with ``q``), 5×
  smaller with a hit twice as long, and 3e-7 with a Kaiser (β = 8) FIR cut off at
  0.8·Nyquist. It cannot be modelled from the estimate (it needs the force's spectrum
  beyond Nyquist).

What made the suite's impact oracle cover 0.59 was not a bias but the **lines'
correlation**: the response noise through ``e^{−t/τ}`` correlates lines ``k`` apart by
``ρ_k ≈ 1/(1 + jπkτ/T)`` (``estimate_likelihood.LineCorrelation``), modelled since.
"""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.posterior import estimate_likelihood as el
from bayesdsm.systems import chain
from bayesdsm.testsim import acquire, true_frf

FS, NPERSEG = 256.0, 1024  # T = 4 s
PRETRIGGER = 16  # acquire's pre-trigger in samples


def _poles(system: bd.System):
    """Poles ``λ_k`` and receptance residues ``R_k`` (2n, n, n) of a viscous system."""
    n = system.n
    Minv = np.linalg.inv(system.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ system.K, -Minv @ system.C]])
    lam, Phi = np.linalg.eig(A)
    B = np.vstack([np.zeros((n, n)), Minv])
    left = Phi[:n]  # displacement rows
    right = np.linalg.solve(Phi, B)
    return lam, np.einsum("ok,ki->koi", left, right)


def _truncation(system, f, tau, T, t0, power):
    """The record's lost tail on lines ``f`` (Hz), in the kind of ``power``: (F, n, n)."""
    lam, R = _poles(system)
    a, w = 1.0 / tau, 2 * np.pi * np.asarray(f)
    s = a + 1j * w
    tail = lam**power * np.exp((lam - a) * T)
    rho = np.exp(-(lam[None] - a - 1j * w[:, None]) * t0)
    return np.einsum("koi,k,fk->foi", R, tail, rho / (s[:, None] - lam[None]))


def test_record_truncation_is_exact_per_pole():
    # lightly damped (0.1-0.2 %) 2-dof chain under a long window (τ = T): the record
    # stops while the windowed modes still ring at e^{-(σ + 1/τ)T} ≈ 0.2-0.3
    M, K = chain([1.0, 0.7], [4e3, 3e3])
    _, C = chain([1.0, 1.0], [0.02, 0.01])
    system = bd.System(M, K, C)
    T = NPERSEG / FS
    est = acquire(
        system, test="impact", fs=FS, nperseg=NPERSEG, n_averages=1, output_noise=0.0,
        tau=T, seed=0,
    )  # fmt: skip
    sel = (est.freqs > 2.0) & (est.freqs < 30.0)
    f, H = est.freqs[sel], est.H[sel]
    top = np.abs(H).max()
    H_true = true_frf(system, est)[sel]
    t0 = (PRETRIGGER + 1) / FS  # the centre of acquire's half-sine of 2 samples
    closed = H_true - _truncation(system, f, T, T, t0, 2)
    # measured: 2.6e-1 of the peak without the term, 3.0e-5 with it (the rest is the
    # decimator's aliasing, see the module docstring): the bound 1e-3 fails without it
    assert np.abs(H - H_true).max() / top > 0.1
    assert np.abs(H - closed).max() / top < 1e-3


def test_truncation_is_negligible_on_the_realistic_suites_settings():
    # T = 4 s, τ = T/5 (acquire's default), the suite's 40 impact systems: the tail is
    # e^{-(ζω + 5/T)T} of a peak. Measured: median 9e-15, max 5.0e-6 of the largest |H|,
    # against the suite's 1-1.3e-4 peak error (the decimator's aliasing): the bound 1e-5
    from realistic_suite import config, system_of

    T = 2048 / 512.0
    f = np.arange(1, 800) / T
    s = 5.0 / T + 2j * np.pi * f
    worst = 0.0
    for i in range(2, 120, 3):
        system = system_of(config(i))
        lam, R = _poles(system)
        H = np.einsum("koi,fk->foi", R * (lam**2)[:, None, None], 1.0 / (s[:, None] - lam[None]))
        tail = _truncation(system, f, T / 5, T, PRETRIGGER / 512.0, 2)
        worst = max(worst, np.abs(tail).max() / np.abs(H).max())
    assert worst < 1e-5


@pytest.fixture(scope="module")
def impact_noise():
    """The first of 16 noisy realisations of one impact test (2-dof, 512 lines), and the
    noise part of each: (R, F, 2, 2)."""
    M, K = chain([1.0, 0.7], [4e3, 3e3])
    _, C = chain([1.0, 1.0], [2.0, 1.0])
    system = bd.System(M, K, C)
    kw = {"test": "impact", "fs": FS, "nperseg": NPERSEG, "n_averages": 2, "seed": 3}
    clean = acquire(system, output_noise=0.0, **kw)
    reps = acquire(system, output_noise=1e-3, realisations=16, **kw)
    return reps[0], np.stack([r.H - clean.H for r in reps])


def test_impact_line_correlation_is_the_response_windows(impact_noise):
    est, err = impact_noise
    e = err / np.sqrt(np.mean(np.abs(err) ** 2, axis=0))
    lags = np.array([1, 2, 4, 8])
    measured = np.array([np.mean(e[:, k:] * np.conj(e[:, :-k])) for k in lags])
    model = el.line_correlation(est.window_force, est.window_response, est.nperseg, est.fs, lags)
    # the random-test formula c^(y) conj(c^(x)), as if the force were stationary noise
    w2 = np.exp(-2 * np.arange(NPERSEG) / FS / est.exponential_tau)
    c = np.array([np.sum(w2 * np.exp(-2j * np.pi * k * np.arange(NPERSEG) / NPERSEG)) for k in lags])
    stationary = np.abs(c / w2.sum()) ** 2
    # 16 realisations × 511 lines × 4 elements: each mean has sd ≈ 1/√32000 ≈ 0.006;
    # the bound 0.04 is 7 sd. Measured |ρ| 0.85, 0.62, 0.37, 0.19 (model) against
    # 0.72, 0.39, 0.14, 0.04 for the stationary formula (off by 0.13-0.24)
    assert np.abs(np.abs(measured) - np.abs(model)).max() < 0.04
    # the phase: the model neglects the hit's e^{-jωt₀} across lines (t₀ = 17/fs here,
    # 0.8 rad at 8 lines); with it, within 0.04 (measured 0.013)
    t0 = (PRETRIGGER + 1) / FS
    hit = np.exp(2j * np.pi * lags * t0 * FS / NPERSEG)
    assert np.abs(measured - model * hit).max() < 0.04
    assert np.abs(np.abs(measured) - stationary).max() > 0.1
    # modelled, and thinned to 3 bins only (τ = T/5: e^{-2·5/3} = 3.6 % beyond T/3)
    assert el.line_step(est) == 3
    assert el.line_step(est.select(slice(None, None, 4))) == 1
    assert isinstance(el.bias_kernel(est), el.LineCorrelation)


def test_line_correlated_likelihood_is_the_dense_gaussian(impact_noise):
    # the whitening D (R ⊗ I) Dᴴ of EstimateLikelihood against the dense complex normal
    from bayesdsm.model.layout import Layout

    est, _ = impact_noise
    sub = est.select(slice(40, 100, 3))
    f = sub.freqs
    w = 2 * np.pi * f
    s = 1.0 / est.exponential_tau + 1j * w
    cov = el.error_covariance(sub) / (np.abs(s) ** 4)[:, None, None, None, None]
    H = sub.H / (s**2)[:, None, None]
    layout = Layout(2, (("K", 1), ("M", 1), ("C", 1)), False)
    lines = el.bias_kernel(est)
    lik = el.EstimateLikelihood(H, w, cov, layout, w, lines, decay=1.0 / est.exponential_tau)
    system = bd.System(*chain([1.0, 0.7], [4e3, 3e3]), chain([1.0, 1.0], [2.0, 1.0])[1])
    theta = layout.pack({"K": system.K, "M": system.M, "C": system.C})
    ll = lik(theta[None])[0]
    F, m = f.size, 4
    e = (lik.model_frf(layout.unpack(theta[None]))[0] - H.reshape(F, m)).ravel()
    Sk = cov.reshape(F, m, m)
    Lk = np.linalg.cholesky(Sk)
    R = lines.matrix(f)
    D = np.zeros((F * m, F * m), dtype=complex)
    for k in range(F):
        D[k * m : (k + 1) * m, k * m : (k + 1) * m] = Lk[k]
    S = D @ np.kron(R, np.eye(m)) @ np.conj(D.T)
    _, logdet = np.linalg.slogdet(S)
    dense = -F * m * np.log(np.pi) - logdet - np.real(np.conj(e) @ np.linalg.solve(S, e))
    assert ll == pytest.approx(dense, rel=1e-9, abs=1e-6)
    # and the lines are not independent: the per-line density differs
    indep = el.EstimateLikelihood(H, w, cov, layout, w, None, decay=1.0 / est.exponential_tau)
    assert abs(indep(theta[None])[0] - dense) > 1.0


def test_line_correlated_normal_equations_are_the_residuals_derivative(impact_noise):
    # the analytic JᵀJ, Jᵀr (per-line Jacobian mixed across lines) against central
    # differences of the residuals: agree to 2e-10 (measured), bound 1e-6
    from bayesdsm.model.layout import Layout

    est, _ = impact_noise
    sub = est.select(slice(20, 200, 2))
    w = 2 * np.pi * sub.freqs
    s = 1.0 / est.exponential_tau + 1j * w
    cov = el.error_covariance(sub) / (np.abs(s) ** 4)[:, None, None, None, None]
    layout = Layout(2, (("K", 1), ("M", 1), ("C", 1)), True)
    lik = el.EstimateLikelihood(
        sub.H / (s**2)[:, None, None], w, cov, layout, w, el.bias_kernel(est),
        decay=1.0 / est.exponential_tau,
    )  # fmt: skip
    M, K = chain([1.0, 0.7], [4e3, 3e3])
    theta = layout.pack({"K": 1.01 * K, "M": M, "C": 1.1 * chain([1.0, 1.0], [2.0, 1.0])[1]}, 0.0)
    A, g = lik.normal_equations(theta)
    P = layout.n_par - 1
    h = 1e-6 * layout.block_scale(theta)[:P]
    sets = np.repeat(theta[None], 2 * P + 1, axis=0)
    i = np.arange(P)
    sets[1 + i, i] += h
    sets[1 + P + i, i] -= h
    r = lik.residuals(sets)
    Jt = (r[1 : 1 + P] - r[1 + P :]) / (2 * h[:, None])
    assert np.abs(A - Jt @ Jt.T).max() < 1e-6 * np.abs(A).max()
    assert np.abs(g - Jt @ r[0]).max() < 1e-6 * np.abs(g).max()


@pytest.fixture(scope="module")
def suite_impact(pmap):
    """The realistic suite's 40 impact datasets (every third), Laplace: its summary."""
    from realistic_suite import N_LINES, N_REPEAT, run_dataset, summarise

    rows = pmap(run_dataset, [(i, N_LINES, N_REPEAT, None, True) for i in range(2, 120, 3)])
    return summarise(rows)["impact"]


@pytest.mark.slow
def test_impact_estimate_and_oracle_cover_on_the_realistic_suite(suite_impact):
    # the suite's 40 impact datasets (every third), Laplace at each mode (about 4 min).
    # Measured 2026-12-21: oracle coverage 0.879 (before the lines' correlation: 0.588),
    # identify(estimate) 0.858 (0.696); median max|Ĉ − C| 3.00e-3 and 3.15e-3 N s/m
    # (3.86e-3 and 5.17e-3; DSM 3.30e-2), estimate/oracle 1.06 (1.33). Bounds: 240
    # indicators, binomial sd 0.019 (independent) to 0.047 (6 per dataset fully
    # correlated) at 0.9; 0.80 is 2.1 sd of the correlated case below 0.9
    s = suite_impact
    assert 0.80 <= s["oracle"]["coverage_90"] <= 0.97
    assert s["estimate_over_oracle_median"] <= 1.2
    assert s["estimate"]["median_max_abs"] < 0.2 * s["dsm"]["median_max_abs"]


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured 2026-12-21 after the merge: identify(estimate) covers 0.792 of the 240 "
    "(Laplace draws kept inside the prior's support, identify(method='laplace')) and 0.783 "
    "with the sampler (all 120 datasets' run); 0.858 with the untruncated Laplace draws "
    "measured on the branch, which were wider than the sampler's posterior",
)
def test_impact_estimate_covers_on_the_realistic_suite(suite_impact):
    # same datasets and bound as above: 0.80 is 2.1 sd of the fully correlated case
    assert 0.80 <= suite_impact["estimate"]["coverage_90"] <= 0.97


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured 2026-12-21 (40 impact datasets, Laplace): identify(estimate) worse than "
    "the DSM on 1 of 40 (3 with LINE_FLOOR 1e-6; free-free, low noise); coverage 0.858 on "
    "the branch, 0.792 after the merge, not within 0.02 of 0.90 (the oracle given the hit "
    "time covers 0.838: the decimator's aliasing bias, 1e-4 of the peaks, is not modelled)",
)
def test_impact_estimate_is_never_worse_than_the_dsm_and_covers_090(suite_impact):
    s = suite_impact
    assert s["estimate_worse_than_dsm"] == 0
    assert abs(s["estimate"]["coverage_90"] - 0.90) <= 0.02
