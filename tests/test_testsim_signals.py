"""Excitation signals and windows: shapes, spectra, seeding, closed-form window damping."""

import numpy as np
import pytest
import scipy.signal as ss

import bayesdsm as bd
from bayesdsm.systems import random_system
from bayesdsm.testsim import (
    TIPS,
    burst_random,
    exponential_window_damping,
    impact,
    impulse_response,
    pseudo_random,
    random,
    window,
)


def test_impact_half_sine_and_roving_layout():
    fs, dur = 10_000.0, 2e-3
    f = impact(500, fs, duration=dur, amplitude=50.0, delay=1e-3, n_in=3)
    assert f.shape == (3, 500, 3)
    assert np.count_nonzero(f[0, :, 1:]) == 0 and np.count_nonzero(f[2, :, :2]) == 0
    np.testing.assert_array_equal(f[0, :, 0], f[1, :, 1])
    t = np.arange(500) / fs
    ref = np.where((t >= 1e-3) & (t <= 3e-3), 50.0 * np.sin(np.pi * (t - 1e-3) / dur), 0.0)
    np.testing.assert_allclose(f[0, :, 0], ref, atol=1e-12)
    # Area of a half-sine: 2 A d/π (trapezoid on 20 samples: relative error ~ (π/20)²/12).
    np.testing.assert_allclose(f[0, :, 0].sum() / fs, 2 * 50.0 * dur / np.pi, rtol=3e-3)
    g = impact(100, 1e4, tip="rubber")
    support = np.flatnonzero(g[0, :, 0] > 1e-9) / 1e4
    assert support.min() > 0 and support.max() < TIPS["rubber"]


def test_pseudo_random_flat_lines_exact_rms_and_seeding():
    fs, n = 256.0, 512
    x = pseudo_random(n, fs, n_in=2, n_blocks=3, band=(10.0, 50.0), rms=2.0, seed=7)
    assert x.shape == (3, n, 2)
    np.testing.assert_allclose(np.sqrt(np.mean(x**2, axis=1)), 2.0, rtol=1e-12)
    X = np.abs(np.fft.rfft(x, axis=1))
    f = np.fft.rfftfreq(n, 1 / fs)
    inside = (f >= 10) & (f <= 50)
    np.testing.assert_allclose(X[:, inside], X[0, inside][0, 0], rtol=1e-10)
    assert X[:, ~inside].max() < 1e-9 * X.max()
    np.testing.assert_array_equal(
        x, pseudo_random(n, fs, n_in=2, n_blocks=3, band=(10.0, 50.0), rms=2.0, seed=7)
    )
    assert not np.array_equal(x[0], x[1])


def test_random_band_limited_and_burst(rng):
    fs, n = 100.0, 2000
    x = random(n, fs, n_in=2, n_blocks=4, band=(5.0, 20.0), rms=3.0, seed=rng)
    X = np.abs(np.fft.rfft(x, axis=1))
    f = np.fft.rfftfreq(n, 1 / fs)
    assert X[:, (f < 5) | (f > 20)].max() < 1e-9 * X.max()
    # Expected RMS 3: the sample variance of 4·2·2000 values with ~4·2·600 independent
    # spectral lines has relative standard error ≈ 1/√(2·4800) ≈ 1 %; allow 5 %.
    np.testing.assert_allclose(np.sqrt(np.mean(x**2)), 3.0, rtol=0.05)
    b = burst_random(1000, fs, burst=0.3, n_in=1, n_blocks=2, seed=1)
    assert np.all(b[:, 300:] == 0) and np.all(b[:, 0] == 0) and np.count_nonzero(b[:, 1:300]) == 598
    np.testing.assert_array_equal(random(50, fs, seed=3), random(50, fs, seed=3))


def test_windows():
    np.testing.assert_array_equal(window("hann", 64, 10.0), ss.get_window("hann", 64))
    np.testing.assert_array_equal(window("rect", 5, 10.0), np.ones(5))
    np.testing.assert_array_equal(window(("force", 0.25), 6, 10.0), [1, 1, 1, 0, 0, 0])
    np.testing.assert_allclose(window(("exponential", 2.0), 4, 10.0), np.exp(-np.arange(4) / 20))


def test_exponential_window_is_a_pole_shift_exactly():
    # h(t) e^{−t/τ} is the impulse response of (M, C + 2σM, K + σC + σ²M), σ = 1/τ:
    # the identity H(s + σ) = ((s+σ)²M + (s+σ)C + K)⁻¹.
    s = random_system(3, seed=4)
    tau = 0.3
    sig = 1 / tau
    shifted = bd.System(s.M, s.K + sig * s.C + sig**2 * s.M, s.C + 2 * sig * s.M)
    t = np.linspace(0, 2, 400)
    np.testing.assert_allclose(
        impulse_response(s, t, output="displacement") * np.exp(-t / tau)[:, None, None],
        impulse_response(shifted, t, output="displacement"),
        rtol=1e-9,
        atol=1e-14,
    )
    fn, zeta = s.modes()
    fn2, zeta2 = exponential_window_damping(fn, zeta, tau)
    fs_ref, z_ref = shifted.modes()
    np.testing.assert_allclose(fn2, fs_ref, rtol=1e-10)
    np.testing.assert_allclose(zeta2, z_ref, rtol=1e-9)
    # First order: Δζ ≈ 1/(τ ω); exact to O(ζ/(τω)) relative.
    np.testing.assert_allclose(zeta2 - zeta, 1 / (tau * 2 * np.pi * fn), rtol=0.05)


def test_signal_validation():
    with pytest.raises(ValueError, match="shorter than two samples"):
        impact(100, 100.0, duration=1e-3)
    with pytest.raises(ValueError, match="tip must be one of"):
        impact(100, 1e4, tip="wood")
    with pytest.raises(TypeError, match="delay must be a float"):
        impact(100, 1e4, delay="soon")
    with pytest.raises(ValueError, match="delay must be a finite"):
        impact(100, 1e4, delay=-1.0)
    with pytest.raises(ValueError, match="exceeds the record"):
        impact(10, 1e4, duration=5e-3)
    with pytest.raises(ValueError, match="band"):
        pseudo_random(64, 64.0, band=(40.0, 10.0))
    with pytest.raises(ValueError, match="holds no line"):
        random(64, 64.0, band=(40.0, 40.1))
    with pytest.raises(ValueError, match="burst must be a fraction"):
        burst_random(64, 64.0, burst=2.0)
    with pytest.raises(TypeError, match="seed"):
        random(64, 64.0, seed="x")
    with pytest.raises(ValueError, match="n_samples must be an int"):
        random(0, 64.0)
    with pytest.raises(ValueError, match="zeta"):
        exponential_window_damping([10.0], [1.5], 1.0)
