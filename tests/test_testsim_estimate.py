"""estimate_frf against analytic FRFs, scipy.signal.csd, Parseval and the sign convention."""

import numpy as np
import pytest
import scipy.signal as ss

import bayesdsm as bd
from bayesdsm.systems import random_system
from bayesdsm.testsim import (
    burst_random,
    discrete_frf,
    periodic_response,
    pseudo_random,
    random,
    simulate,
)


def relmax(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.mark.parametrize("window", ["hann", "rect"])
def test_spectra_identical_to_scipy_csd(window, rng):
    fs, n = 100.0, 1000
    x = rng.standard_normal(n)
    y = np.convolve(x, [0.5, -0.3, 0.2], mode="same") + 0.1 * rng.standard_normal(n)
    est = bd.estimate_frf(
        x[None, :, None], y[None, :, None], fs, window=window, nperseg=128, overlap=0.5
    )
    win = "boxcar" if window == "rect" else "hann"
    kw = dict(fs=fs, window=win, nperseg=128, noverlap=64, detrend=False)
    f, Pyx = ss.csd(x, y, **kw)  # SciPy's csd(x, y) = E[conj(X) Y] = our G_yx
    _, Pxx = ss.welch(x, **kw)
    _, Pyy = ss.welch(y, **kw)
    np.testing.assert_allclose(est.freqs, f[1:], rtol=1e-15)
    np.testing.assert_allclose(est.Gyx[:, 0, 0], Pyx[1:], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(est.Gxx[:, 0, 0].real, Pxx[1:], rtol=1e-12)
    np.testing.assert_allclose(est.Gyy[:, 0, 0].real, Pyy[1:], rtol=1e-12)
    np.testing.assert_allclose(est.H[:, 0, 0], Pyx[1:] / Pxx[1:], rtol=1e-12)
    _, coh = ss.coherence(x, y, **kw)
    np.testing.assert_allclose(est.coherence[:, 0], coh[1:], rtol=1e-10)
    assert est.n_averages == 1 + (n - 128) // 64


def test_block_average_equals_mean_of_scipy(rng):
    x = rng.standard_normal((3, 512))
    y = rng.standard_normal((3, 512))
    est = bd.estimate_frf(x[..., None], y[..., None], 10.0, nperseg=128, overlap=0.25)
    ref = np.mean(
        [ss.csd(x[b], y[b], fs=10.0, nperseg=128, noverlap=32, detrend=False)[1] for b in range(3)],
        axis=0,
    )
    np.testing.assert_allclose(est.Gyx[:, 0, 0], ref[1:], rtol=1e-12, atol=1e-16)


def test_parseval_rect_window(rng):
    # Σ_k G_xx(f_k) Δf over the lines > 0, plus the dropped 0 Hz line (mean²), is the
    # mean square: an identity of the DFT for one rectangular segment.
    fs, n = 50.0, 400
    x = rng.standard_normal((1, n, 1)) + 0.3
    est = bd.estimate_frf(x, x, fs, window="rect")
    power = est.Gxx[:, 0, 0].real.sum() * fs / n + x.mean() ** 2
    np.testing.assert_allclose(power, np.mean(x**2), rtol=1e-12)


def test_sign_convention_against_analytic_receptance():
    # exp(+jωt): a passive receptance has Imag H <= 0 and Imag H⁻¹ = ωc > 0. A conjugated
    # cross-spectrum would give +Imag H and a negative damping.
    s = bd.System(np.eye(1), np.eye(1) * 4e4, np.eye(1) * 8.0)
    fs, n = 256.0, 512
    u = pseudo_random(n, fs, seed=3)
    y = periodic_response(s, u, fs)
    est = bd.estimate_frf(u, y, fs, window="rect")
    H = s.frf(est.freqs)
    est_H, H = est.H[:-1], H[:-1]  # the Nyquist line carries no force
    assert relmax(est_H, H) < 1e-10
    assert np.all(est_H.imag < 0)
    c = np.linalg.inv(est.H[:-1]).imag[:, 0, 0] / (2 * np.pi * est.freqs[:-1])
    np.testing.assert_allclose(c, 8.0, rtol=1e-8)


@pytest.mark.parametrize("method", ["H1", "H2", "Hv"])
def test_mimo_pseudo_random_rect_is_exact(method):
    # Periodic steady state, whole periods, rectangular window: no leakage, no noise,
    # so every estimator returns H on the lines (the Nyquist line is never excited).
    s = random_system(3, seed=4)
    fs, n = 128.0, 256
    u = pseudo_random(n, fs, n_in=3, n_blocks=5, band=(1.0, 60.0), seed=2)
    y = periodic_response(s, u, fs)
    est = bd.estimate_frf(u, y, fs, method=method, window="rect")
    k = (est.freqs >= 1.0) & (est.freqs <= 60.0)
    assert relmax(est.H[k], s.frf(est.freqs[k])) < 1e-9
    np.testing.assert_allclose(est.coherence[k], 1.0, atol=1e-9)


def test_h2_with_more_outputs_uses_pseudo_inverse():
    s = random_system(4, seed=8)
    fs, n = 128.0, 256
    u = pseudo_random(n, fs, n_in=2, n_blocks=4, band=(1.0, 60.0), seed=5)
    y = periodic_response(s, u, fs, inputs=[0, 2])
    est = bd.estimate_frf(u, y, fs, method="H2", window="rect")
    k = (est.freqs >= 1.0) & (est.freqs <= 60.0)
    assert relmax(est.H[k], s.frf(est.freqs[k])[:, :, [0, 2]]) < 1e-9


def test_burst_random_error_vanishes_as_records_grow():
    # Burst random from rest, rectangular window: against the exact sampled FRF the only
    # error is the response beyond the record, ~ e^{−σ(T − T_burst)} with σ the slowest
    # modal decay rate (7.4/s here), so each added 0.5 s divides it by e^{0.5σ} ≈ 40;
    # the factor 0.2 allows for the changing line grid and burst realisation.
    s = random_system(2, seed=6, zeta=(0.02, 0.03))
    zw = min(
        -np.real(
            np.linalg.eigvals(
                np.block(
                    [
                        [np.zeros((2, 2)), np.eye(2)],
                        [-np.linalg.solve(s.M, s.K), -np.linalg.solve(s.M, s.C)],
                    ]
                )
            )
        )
    )
    fs = 128.0
    errs = []
    for T in (1.0, 1.5, 2.0):
        n = int(T * fs)
        u = burst_random(n, fs, burst=0.25 / T, n_in=2, n_blocks=8, seed=11)
        y = simulate(s, u, fs)
        est = bd.estimate_frf(u, y, fs, window="rect")
        errs.append(relmax(est.H, discrete_frf(s, est.freqs, fs)))
    assert errs[0] / errs[1] > 0.2 * np.exp(0.5 * zw) and errs[1] / errs[2] > 0.2 * np.exp(0.5 * zw)
    assert errs[2] < 1e-4


def test_random_hann_bias_shrinks_with_frequency_resolution():
    # Continuous MIMO random excitation, no noise, Hann window: the error at the
    # resonance is the window's leakage bias, which scales like (Δf/B)² for Δf ≪ B
    # (B ≈ 2.3 Hz, the half-power bandwidth here): halving Δf divides it by a ratio
    # that tends to 4 from below as Δf/B → 0 (Δf/B = 0.9 … 0.1 here). The random part
    # of the leakage error (~1/√n_avg, n_avg >= 380) stays below 1 % of it.
    s = random_system(2, seed=6, zeta=(0.02, 0.03))
    fs = 128.0
    u = random(100_000, fs, n_in=2, seed=13)
    y = simulate(s, u, fs)
    errs = []
    for nperseg in (64, 128, 256, 512):
        est = bd.estimate_frf(u[:, 1000:], y[:, 1000:], fs, nperseg=nperseg)
        Hd = discrete_frf(s, est.freqs, fs)
        errs.append(relmax(est.H, Hd))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios > 2.0) and np.all(np.diff(ratios) > 0) and ratios[-1] > 2.8


def test_cyclic_averaging_removes_leakage_of_periodic_data():
    # A multisine periodic in nperseg samples, cut in segments of 3 periods: cyclic
    # averaging of the 3 cycles returns exactly one period, so a rect window is exact.
    s = random_system(2, seed=3)
    fs, n = 128.0, 128
    u = pseudo_random(n, fs, n_in=2, n_blocks=3, band=(2, 50), seed=1)
    y = periodic_response(s, u, fs)
    U, Y = np.tile(u, (1, 3, 1)), np.tile(y, (1, 3, 1))
    est = bd.estimate_frf(U, Y, fs, window="rect", nperseg=n, cyclic=3)
    k = (est.freqs >= 2) & (est.freqs <= 50)
    assert est.freqs.size == n // 2
    assert relmax(est.H[k], s.frf(est.freqs[k])) < 1e-9


def test_roving_impact_mimo_equals_column_ratios():
    s = random_system(3, seed=2)
    fs, n = 256.0, 1024
    u = bd.testsim.impact(n, fs, duration=0.01, n_in=3)
    y = simulate(s, u, fs)
    est = bd.estimate_frf(u, y, fs, window="rect")
    U = np.fft.rfft(u, axis=1)[:, 1:]
    Y = np.fft.rfft(y, axis=1)[:, 1:]
    ratio = np.stack([Y[j] / U[j, :, j : j + 1] for j in range(3)], axis=2)
    np.testing.assert_allclose(est.H, ratio, rtol=1e-10)


def test_window_pair_and_exponential_window():
    # A force window on the force and an exponential window on the response of a
    # 1-dof impact test: the estimate is the FRF of the system with shifted poles,
    # H(s + 1/τ), up to the hold error of the sampled pulse, O((ωh)²/12) < 8e-3 below
    # 100 Hz at fs = 2048 Hz; the window's own effect is > 30 %.
    s = bd.System(np.eye(1), np.eye(1) * 4e4, np.eye(1) * 4.0)
    fs, n, tau = 2048.0, 8192, 0.5
    u = bd.testsim.impact(n, fs, duration=1e-3)
    y = simulate(s, u, fs)
    est = bd.estimate_frf(u, y, fs, window=(("force", 0.01), ("exponential", tau)))
    sig = 1 / tau
    shifted = bd.System(s.M, s.K + sig * s.C + sig**2 * s.M, s.C + 2 * sig * s.M)
    k = est.freqs < 100
    assert relmax(est.H[k], shifted.frf(est.freqs[k])) < 8e-3
    assert relmax(est.H[k], s.frf(est.freqs[k])) > 0.3


def test_validation_errors(rng):
    x = rng.standard_normal((2, 64, 1))
    with pytest.raises(ValueError, match="share"):
        bd.estimate_frf(x, x[:, :32], 10.0)
    with pytest.raises(ValueError, match="forces must be 3-D"):
        bd.estimate_frf(x[0], x[0], 10.0)
    with pytest.raises(ValueError, match="method must be one of"):
        bd.estimate_frf(x, x, 10.0, method="H3")
    with pytest.raises(ValueError, match="window must be one of"):
        bd.estimate_frf(x, x, 10.0, window="kaiser")
    with pytest.raises(ValueError, match="needs its tau"):
        bd.estimate_frf(x, x, 10.0, window="exponential")
    with pytest.raises(ValueError, match="width must be finite"):
        bd.estimate_frf(x, x, 10.0, window=("force", -1.0))
    with pytest.raises(ValueError, match="takes no parameter"):
        bd.estimate_frf(x, x, 10.0, window=("hann", 2.0))
    with pytest.raises(ValueError, match="overlap"):
        bd.estimate_frf(x, x, 10.0, overlap=1.0)
    with pytest.raises(ValueError, match="exceeds the block length"):
        bd.estimate_frf(x, x, 10.0, nperseg=128)
    with pytest.raises(ValueError, match="nperseg must be an int"):
        bd.estimate_frf(x, x, 10.0, nperseg=1)
    with pytest.raises(ValueError, match="fs must be finite"):
        bd.estimate_frf(x, x, 0.0)
    with pytest.raises(TypeError, match="responses must be real"):
        bd.estimate_frf(x, x + 1j, 10.0)
    two = rng.standard_normal((1, 64, 2))
    with pytest.raises(ValueError, match="singular"):
        bd.estimate_frf(two, x[:1], 10.0, window="rect")
    with pytest.raises(ValueError, match="n_out >= n_in"):
        bd.estimate_frf(rng.standard_normal((4, 64, 2)), x[:1].repeat(4, 0), 10.0, method="H2")


def test_parseval_hann_window(rng):
    # With one segment: Σ_{k>0} G_xx Δf plus the dropped 0 Hz line |X_0|²/(fs Σw²)·Δf
    # equals Σ (x w)² / Σ w², the window-weighted mean square (Parseval for x·w).
    fs, n = 40.0, 256
    x = rng.standard_normal((1, n, 1))
    est = bd.estimate_frf(x, x, fs, window="hann")
    w = ss.get_window("hann", n)
    dc = np.abs(np.sum(x[0, :, 0] * w)) ** 2 / (n * np.sum(w**2))
    power = est.Gxx[:, 0, 0].real.sum() * fs / n + dc
    np.testing.assert_allclose(power, np.sum((x[0, :, 0] * w) ** 2) / np.sum(w**2), rtol=1e-12)


def test_hv_lies_between_h1_and_h2_with_noise_on_both(rng):
    # SISO with noise on force and response: |H1| <= |Hv| <= |H2| on every line, an
    # identity of the estimators (H1 = G_yx/G_xx, H2 = G_yy/G_xy, Hv the TLS root between).
    s = bd.System(np.eye(1), np.eye(1) * 1e4, np.eye(1) * 5.0)
    fs, n = 128.0, 256
    u = pseudo_random(n, fs, n_blocks=20, band=(1, 60), seed=4)
    y = periodic_response(s, u, fs)
    un = u + 0.05 * u.std() * rng.standard_normal(u.shape)
    yn = y + 0.05 * y.std() * rng.standard_normal(y.shape)
    H1, H2, Hv = (
        bd.estimate_frf(un, yn, fs, method=m, window="rect").H[:, 0, 0] for m in ("H1", "H2", "Hv")
    )
    assert np.all(np.abs(H1) <= np.abs(Hv) * (1 + 1e-12))
    assert np.all(np.abs(Hv) <= np.abs(H2) * (1 + 1e-12))
    # Same phase: the three differ only by a real factor per line for SISO.
    np.testing.assert_allclose(np.angle(Hv / H1), 0, atol=1e-9)
    np.testing.assert_allclose(np.angle(H2 / H1), 0, atol=1e-9)


def test_h1_variance_under_output_noise_matches_theory():
    # Periodic input, white output noise of std σ per sample, rect window: on each line
    # H1 − H = Σ_b N_b X_b* / Σ_b |X_b|², with E|N_b|² = n σ², so E|H1 − H|² =
    # n σ² / Σ_b |X_b|². The mean of the normalised squared error over L = 500 lines is
    # a χ²(2L)/2L variable: mean 1, std 1/√L = 4.5 %; allow 4.5 std = 20 %.
    s = random_system(1, seed=3)
    fs, n, nb, sigma = 1024.0, 1024, 8, 1e-6
    u = pseudo_random(n, fs, n_blocks=nb, band=(1.0, 500.0), seed=9)
    y = periodic_response(s, u, fs) + sigma * np.random.default_rng(5).standard_normal((nb, n, 1))
    est = bd.estimate_frf(u, y, fs, window="rect")
    k = (est.freqs >= 1.0) & (est.freqs <= 500.0)
    sum_x2 = np.sum(np.abs(np.fft.rfft(u[:, :, 0], axis=1)[:, 1:]) ** 2, axis=0)[k]
    z = np.abs(est.H[k, 0, 0] - s.frf(est.freqs[k])[:, 0, 0]) ** 2 * sum_x2 / (n * sigma**2)
    assert k.sum() == 500
    assert abs(z.mean() - 1) < 0.2
