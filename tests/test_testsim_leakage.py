"""Leakage: closed form vs time-domain truncation, the seed's procedure and its Figs. 12–14."""

import numpy as np
import pytest
import scipy.linalg as sla

import bayesdsm as bd
from bayesdsm.systems import random_system
from bayesdsm.testsim import impulse_response, leakage_model, seed_leakage, truncated_frf

KIND_P = {"displacement": 0, "velocity": 1, "acceleration": 2}


def relmax(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def expm_truncated(s, fs, n, output):
    """Independent time-domain computation: h_n = C_out e^{A nΔt} B (+ D/Δt at n = 0)."""
    m = s.n
    Mi = np.linalg.inv(s.M)
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-Mi @ s.K, -Mi @ s.C]])
    B = np.vstack([np.zeros((m, m)), Mi])
    C = {
        "displacement": np.hstack([np.eye(m), np.zeros((m, m))]),
        "velocity": np.hstack([np.zeros((m, m)), np.eye(m)]),
        "acceleration": np.hstack([-Mi @ s.K, -Mi @ s.C]),
    }[output]
    Ad = sla.expm(A / fs)
    X, h = B.copy(), []
    for _ in range(n):
        h.append(C @ X)
        X = Ad @ X
    h = np.array(h)
    if output == "acceleration":
        h[0] += Mi * fs
    return np.fft.rfft(h, axis=0)[1:] / fs  # in the measured kind


@pytest.mark.parametrize("name", ["seed6", "seed4", "random3"])
@pytest.mark.parametrize("output", ["displacement", "velocity", "acceleration"])
def test_closed_form_equals_time_domain_truncation(name, output):
    s = {"seed6": bd.seed_6dof(), "seed4": bd.seed_4dof(), "random3": random_system(3, seed=1)}[name]
    fs, n = 256.0, 300
    f, H_time = truncated_frf(s, fs, n, output=output, kind="receptance")
    H_closed = leakage_model(s, f, n / fs, fs=fs, output=output)
    # Both are sums of ~10² terms of size |H|max: round-off ~1e-13 relative.
    assert relmax(H_closed, H_time) < 1e-12
    # And both agree with an expm-based state-space computation, whose 300 repeated
    # products e^{AΔt}ⁿ accumulate ~n·eps·cond ≈ 1e-11 (rigid-body ramps included).
    ref = expm_truncated(s, fs, n, output) / ((2j * np.pi * f) ** KIND_P[output])[:, None, None]
    assert relmax(H_time, ref) < 1e-9


def test_periodised_closed_form_equals_periodic_record():
    # A steady state of period T0 = 3 T_trunc... built by summing shifted impulse
    # responses over 60 periods (e^{−σ·60·T0} < 1e-30), then cut at N samples.
    s = bd.seed_4dof()
    fs, n0, n = 128.0, 96, 80
    t = np.arange(60 * n0) / fs
    h = impulse_response(s, t).reshape(60, n0, 4, 4).sum(axis=0)[:n]
    h[0] += np.linalg.inv(s.M) * fs
    f = np.fft.rfftfreq(n, 1 / fs)[1:]
    H_time = np.fft.rfft(h, axis=0)[1:] / fs
    H_closed = leakage_model(s, f, n / fs, fs=fs, period=n0 / fs, kind="accelerance")
    assert relmax(H_closed, H_time) < 1e-12


def test_continuous_truncation_converges_to_frf():
    # The bias of the continuous model is Σ G_r e^{(λ_r − jω)T}/(jω − λ_r): it decays
    # like e^{−σ_min T}; σ_min = ζ₁ω₁ = 0.67/s for the seed's 6-dof chain, so 10 s more
    # of record divide it by e^{6.7} ≈ 800 (allow a factor 3 for the peak moving).
    s = bd.seed_6dof()
    f = np.linspace(2.0, 110.0, 300)
    H = s.frf(f)
    errs = [relmax(leakage_model(s, f, T), H) for T in (10.0, 20.0, 30.0)]
    assert errs[0] / errs[1] > np.exp(6.7) / 3 and errs[1] / errs[2] > np.exp(6.7) / 3
    assert errs[2] < 1e-6


def test_seed_procedure_without_truncation_is_exact():
    # Steps 1–7 with n_truncated = n_samples: the periodic record is exactly periodic,
    # so H1 returns the analytic FRF on every line but Nyquist (irfft keeps Re there).
    r = seed_leakage(bd.seed_6dof(), 256.0, 1024, 1024)
    assert relmax(r.H[:-1], r.H_exact[:-1]) < 1e-9
    assert r.record_length_s == 4.0


def diag_L(H, f, band=(5.0, 110.0)):
    k = (f > band[0]) & (f < band[1])
    return np.einsum("kii->ki", np.linalg.inv(H[k]).imag)


def test_seed_observation_negative_damping_from_leakage():
    # Figs. 12–13: with a slightly smaller block (2000 of 2048 samples) every diagonal
    # element of L(ω) = Imag H⁻¹ goes negative over a wide band; without it none does
    # (L = ωC is PSD with positive diagonal).
    s = bd.seed_6dof()
    leaky = seed_leakage(s, 256.0, 2048, 2000)
    neg = (diag_L(leaky.H, leaky.freqs) < 0).mean(axis=0)
    assert np.all(neg > 0.3)
    assert np.all(diag_L(leaky.H_exact, leaky.freqs) > 0)
    # A real hammer pulse (4 ms at 2048 Hz: 8 samples) and a record shorter than the
    # decay (1.56 s; mode 1 decays with 1.5 s) make the end masses' damping negative; a
    # record of 12.5 s (e^-8.4 left) does not.
    short = seed_leakage(s, 2048.0, 32768, 3200, excitation="impact", pulse_duration=0.004)
    long = seed_leakage(s, 2048.0, 32768, 25600, excitation="impact", pulse_duration=0.004)
    neg_short = (diag_L(short.H, short.freqs) < 0).mean(axis=0)
    assert neg_short[0] > 0.1 and neg_short[-1] > 0.1
    assert np.all(diag_L(long.H, long.freqs) > 0)


def test_seed_observation_low_frequency_singular_values():
    # Fig. 14: the leakage changes the (lowest) singular values most at low frequency.
    r = seed_leakage(bd.seed_6dof(), 256.0, 2048, 2000)
    sv = np.linalg.svd(r.H, compute_uv=False)
    sv0 = np.linalg.svd(r.H_exact, compute_uv=False)
    change = np.abs(sv[:, -1] / sv0[:, -1] - 1)
    low, high = r.freqs < 20, r.freqs > 60
    assert np.median(change[low]) > 1.0 > 0.1 > np.median(change[high])


def test_leakage_validation():
    s = bd.seed_6dof()
    with pytest.raises(ValueError, match="n_truncated must be <="):
        seed_leakage(s, 256.0, 100, 200)
    with pytest.raises(ValueError, match="excitation must be one of"):
        seed_leakage(s, 256.0, 100, 50, excitation="sweep")
    with pytest.raises(ValueError, match="period must be >="):
        leakage_model(s, [1.0, 2.0], 2.0, period=1.0)
    with pytest.raises(ValueError, match="rigid-body"):
        leakage_model(s, [1.0, 2.0], 2.0, period=2.0, output="displacement")
    with pytest.raises(ValueError, match="integer"):
        leakage_model(s, [1.0, 2.0], 1.0001, fs=100.0)
    with pytest.raises(ValueError, match="viscously damped"):
        leakage_model(bd.System(s.M, s.K, D=0.01 * s.K), [1.0], 1.0)
    with pytest.raises(ValueError, match="freqs must be > 0"):
        leakage_model(s, [0.0, 1.0], 1.0)
    with pytest.raises(ValueError, match="t must be"):
        impulse_response(s, [-1.0])


def test_impulse_response_closed_forms():
    # 1 dof: h(t) = e^{−ζωt} sin(ω_d t)/(m ω_d); velocity and acceleration its derivatives.
    m, k, c = 2.0, 5e4, 8.0
    s = bd.System(np.eye(1) * m, np.eye(1) * k, np.eye(1) * c)
    t = np.linspace(0, 1.5, 700)
    w = np.sqrt(k / m)
    z = c / (2 * np.sqrt(k * m))
    wd = w * np.sqrt(1 - z**2)
    e = np.exp(-z * w * t)
    h = e * np.sin(wd * t) / (m * wd)
    hv = e * (wd * np.cos(wd * t) - z * w * np.sin(wd * t)) / (m * wd)
    ha = e * ((z**2 * w**2 - wd**2) * np.sin(wd * t) - 2 * z * w * wd * np.cos(wd * t)) / (m * wd)
    for out, ref in [("displacement", h), ("velocity", hv), ("acceleration", ha)]:
        got = impulse_response(s, t, output=out)[:, 0, 0]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    # MDOF, proportional damping, free-free: Σ_r φ_r φ_rᵀ e^{−ζ_rω_r t} sin(ω_dr t)/ω_dr + P t.
    s6 = bd.seed_6dof()
    lam, phi = sla.eigh(s6.K, s6.M)
    ref = np.outer(t, np.outer(phi[:, 0], phi[:, 0])).reshape(-1, 6, 6)
    for r in range(1, 6):
        wr = np.sqrt(lam[r])
        zr = 5e-5 * wr / 2
        wdr = wr * np.sqrt(1 - zr**2)
        g = np.exp(-zr * wr * t) * np.sin(wdr * t) / wdr
        ref = ref + g[:, None, None] * np.outer(phi[:, r], phi[:, r])
    got = impulse_response(s6, t, output="displacement")
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-11 * np.abs(ref).max())


def test_seed_procedure_random_force_without_truncation_is_exact():
    r = seed_leakage(random_system(3, seed=2), 128.0, 256, 256, excitation="random", seed=4)
    assert relmax(r.H[:-1], r.H_exact[:-1]) < 1e-9
    r2 = seed_leakage(random_system(3, seed=2), 128.0, 256, 256, excitation="random", seed=4)
    np.testing.assert_array_equal(r.H, r2.H)
