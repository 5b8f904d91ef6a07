"""Measurement effects against independent analytic truth (direct models, transforms)."""

import numpy as np
import pytest
from scipy.integrate import trapezoid

import bayesdsm as bd
from bayesdsm.systems import random_system
from bayesdsm.testsim import (
    add_dynamic_stiffness,
    add_unmeasured_mode,
    channel_delay,
    channel_gain,
    exponential_window,
    mass_loading,
    measured_subset,
    remove_exponential_window,
    roving_sensor_mass,
    unmeasured_mode,
)

F = np.linspace(2.0, 150.0, 181)


def _system(n=4, seed=3):
    s = random_system(n, seed)
    _, Kchain = bd.chain(np.ones(n), np.linspace(1.0, 2.0, n), grounded=(True, False))
    return bd.System(s.M, s.K, s.C, 300.0 * Kchain)  # add a structural part D


def _scale(H):
    return np.abs(H).max()


# ---------------------------------------------------------------- exponential window


def test_window_system_equals_complex_frequency_closed_form():
    s = _system()
    tau = 0.3
    w = 2 * np.pi * F - 1j / tau  # ω − j/τ
    S = s.K - (w**2)[:, None, None] * s.M + 1j * w[:, None, None] * s.C + 1j * s.D
    np.testing.assert_allclose(
        exponential_window(s, tau).frf(F),
        np.linalg.inv(S),
        rtol=1e-10,
        atol=1e-12 * _scale(np.linalg.inv(S)),
    )


def test_window_shifts_every_pole_by_minus_one_over_tau():
    s = _system()
    tau = 0.2

    def poles(sys):
        n = sys.n
        Minv = np.linalg.inv(sys.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ (sys.K + 1j * sys.D), -Minv @ sys.C]])
        return np.sort_complex(np.linalg.eigvals(A))

    np.testing.assert_allclose(
        poles(exponential_window(s, tau)), poles(s) - 1 / tau, rtol=1e-9, atol=1e-9
    )


def test_window_sdof_against_fourier_integral_of_windowed_impulse_response():
    # Independent truth: h(t) = e^{-ζΩt} sin(Ω_d t)/(m Ω_d), windowed by e^{-t/τ}, and its
    # Fourier integral ∫ h(t) e^{-t/τ} e^{-jωt} dt by the trapezoid rule. Step dt = 2e-5 s:
    # the rule's relative error ~ (ω_max dt)²/12 ≈ 1e-6 at 150 Hz; the tail past 12 time
    # constants is below e^{-12} ≈ 6e-6 of the peak response.
    m, k, zeta, tau = 1.5, 4.0e5, 0.02, 0.05
    Om = np.sqrt(k / m)
    Od = Om * np.sqrt(1 - zeta**2)
    s = bd.System(np.array([[m]]), np.array([[k]]), np.array([[2 * zeta * Om * m]]))
    a = zeta * Om + 1 / tau
    t = np.arange(0.0, 12.0 / a, 2e-5)
    hw = np.exp(-a * t) * np.sin(Od * t) / (m * Od)
    f = np.linspace(5.0, 150.0, 30)
    Hq = trapezoid(hw[None, :] * np.exp(-1j * 2 * np.pi * f[:, None] * t[None, :]), t, axis=1)
    Hw = exponential_window(s, tau).frf(f)[:, 0, 0]
    np.testing.assert_allclose(Hw, Hq, rtol=0, atol=2e-5 * np.abs(Hq).max())


def test_window_added_damping_is_mass_proportional():
    s = _system()
    tau = 0.5
    ws = exponential_window(s, tau)
    np.testing.assert_allclose(ws.C - s.C, 2 * s.M / tau, rtol=1e-12)
    np.testing.assert_allclose(ws.K - s.K, s.C / tau + s.M / tau**2, rtol=1e-12)
    # and DSM on the windowed FRF identifies exactly that viscous system
    res = bd.dsm(ws.frf(F), F, damping="viscous+structural")
    np.testing.assert_allclose(res.C, s.C + 2 * s.M / tau, rtol=1e-6, atol=1e-8 * np.abs(ws.C).max())


def test_known_window_is_removed_from_the_identified_model():
    s = random_system(4, 5)
    tau = 0.25
    back = remove_exponential_window(exponential_window(s, tau), tau)
    np.testing.assert_allclose(back.C, s.C, rtol=1e-10, atol=1e-10 * np.abs(s.C).max())
    np.testing.assert_allclose(back.K, s.K, rtol=1e-10)
    # from data: identify on the windowed FRF, then remove the known window
    res = bd.dsm(exponential_window(s, tau).frf(F), F)
    fixed = remove_exponential_window(bd.System(res.M, res.K, res.C), tau)
    np.testing.assert_allclose(fixed.C, s.C, rtol=1e-6, atol=1e-6 * np.abs(s.C).max())


def test_window_validation():
    s = _system()
    with pytest.raises(ValueError, match="tau"):
        exponential_window(s, 0.0)
    with pytest.raises(TypeError, match="system"):
        exponential_window(np.eye(2), 1.0)
    extra = bd.System(s.M, s.K, L_extra=lambda w: np.zeros((w.size, s.n, s.n)))
    with pytest.raises(ValueError, match="L_extra"):
        exponential_window(extra, 1.0)


# ---------------------------------------------------------------- mass loading


def _loaded(s, dofs, masses, stiffs):
    M, K = s.M.copy(), s.K.copy()
    M[dofs, dofs] += masses
    K[dofs, dofs] += stiffs
    return bd.System(M, K, s.C, s.D)


def test_roving_shaker_equals_direct_inversion_per_column():
    s = _system()
    ma = np.array([0.05, 0.1, 0.02, 0.08])
    ka = np.array([1e3, 0.0, 5e2, 2e3])
    Hm = mass_loading(s.frf(F), F, ma, ka, test="roving")
    for j in range(s.n):  # loop over matrix size
        truth = _loaded(s, [j], ma[j], ka[j]).frf(F)[:, :, j]
        np.testing.assert_allclose(Hm[:, :, j], truth, rtol=1e-9, atol=1e-12 * _scale(truth))


def test_mimo_equals_direct_inversion_with_all_shakers():
    s = _system()
    ma, ka = np.array([0.05, 0.1, 0.02, 0.08]), 800.0
    Hm = mass_loading(s.frf(F), F, ma, ka, test="mimo")
    truth = _loaded(s, np.arange(4), ma, ka).frf(F)
    np.testing.assert_allclose(Hm, truth, rtol=1e-9, atol=1e-12 * _scale(truth))


def test_reciprocity_broken_by_roving_not_by_mimo():
    s = _system()
    H = s.frf(F)
    asym = lambda A: np.abs(A - np.swapaxes(A, -1, -2)).max() / _scale(A)  # noqa: E731
    assert asym(H) < 1e-12
    assert asym(mass_loading(H, F, 0.05, test="mimo")) < 1e-10
    assert asym(mass_loading(H, F, 0.05, test="roving")) > 1e-3
    assert asym(roving_sensor_mass(H, F, 0.05)) > 1e-3


def test_roving_attachments_break_reciprocity_by_the_exact_ratio():
    # column j scaled by 1/(1 + z_j H_jj): H'_ij / H'_ji = (1 + z_i H_ii) / (1 + z_j H_jj);
    # a roving sensor scales rows instead, giving the reciprocal ratio.
    s = _system()
    H = s.frf(F)
    m = np.array([0.05, 0.1, 0.02, 0.08])
    z = -((2 * np.pi * F)[:, None] ** 2) * m
    d = 1 + z * np.diagonal(H, axis1=1, axis2=2)
    Hs, Hr = mass_loading(H, F, m), roving_sensor_mass(H, F, m)
    for i, j in [(0, 1), (2, 3), (0, 3)]:
        np.testing.assert_allclose(Hs[:, i, j] / Hs[:, j, i], d[:, i] / d[:, j], rtol=1e-9)
        np.testing.assert_allclose(Hr[:, i, j] / Hr[:, j, i], d[:, j] / d[:, i], rtol=1e-9)


def test_mass_loading_batch_axis_and_zero_mass():
    s = _system()
    H = s.frf(F)
    Hb = np.stack([H, 2 * H, H.conj()])
    for test in ("roving", "mimo"):
        out = mass_loading(Hb, F, 0.03, test=test)
        assert out.shape == Hb.shape
        for b in range(3):
            np.testing.assert_allclose(out[b], mass_loading(Hb[b], F, 0.03, test=test), rtol=1e-12)
        np.testing.assert_allclose(mass_loading(H, F, 0.0, test=test), H, rtol=1e-12)


def test_mass_loading_lowers_the_natural_frequencies():
    s = _system()
    f = np.linspace(1.0, 200.0, 20000)
    H0 = s.frf(f)
    H1 = mass_loading(H0, f, 0.2, test="mimo")
    peak = lambda H: f[np.argmax(np.abs(H[:, 0, 0]))]  # noqa: E731
    assert peak(H1) < peak(H0)


def test_roving_sensor_equals_direct_inversion_per_row():
    s = _system()
    ms = np.array([0.01, 0.03, 0.02, 0.05])
    Hm = roving_sensor_mass(s.frf(F), F, ms)
    for i in range(s.n):
        truth = _loaded(s, [i], ms[i], 0.0).frf(F)[:, i, :]
        np.testing.assert_allclose(Hm[:, i, :], truth, rtol=1e-9, atol=1e-12 * _scale(truth))


@pytest.mark.parametrize(
    ("call", "err", "match"),
    [
        (lambda H: mass_loading(H, F, -0.1), ValueError, "added_mass"),
        (lambda H: mass_loading(H, F, [0.1, 0.2]), ValueError, "added_mass"),
        (lambda H: mass_loading(H, F, 0.1, -5.0), ValueError, "added_stiffness"),
        (lambda H: mass_loading(H, F, 0.1, test="siso"), ValueError, "test"),
        (lambda H: mass_loading(H[:, :, :2], F, 0.1), ValueError, "square"),
        (lambda H: mass_loading(H, F[:-1], 0.1), ValueError, "freqs"),
        (lambda H: mass_loading(H.real, F, 0.1), TypeError, "complex"),
        (lambda H: roving_sensor_mass(H, F, np.nan), ValueError, "mass"),
        (lambda H: channel_gain(H, 4, 1.1), ValueError, "channel"),
        (lambda H: channel_gain(H, 1.0, 1.1), TypeError, "channel"),
        (lambda H: channel_gain(H, 0, 0.0), ValueError, "gain"),
        (lambda H: channel_gain(H, 0, np.inf), ValueError, "gain"),
        (lambda H: channel_delay(H, F, 0, "1ms"), TypeError, "delay_s"),
        (lambda H: channel_delay(H[0], F, 0, 1e-3), ValueError, "ndim"),
    ],
)
def test_validation_errors(call, err, match):
    with pytest.raises(err, match=match):
        call(_system().frf(F))


# ---------------------------------------------------------------- channel errors


def test_gain_inverts_and_reversed_polarity_flips_the_damping_sign():
    s = _system()
    H = s.frf(F)
    Hg = channel_gain(H, 2, 1.3)
    np.testing.assert_allclose(channel_gain(Hg, 2, 1 / 1.3), H, rtol=1e-14)
    np.testing.assert_array_equal(np.delete(Hg, 2, axis=1), np.delete(H, 2, axis=1))
    # gain g on row i: H' = G H, S' = S G⁻¹: column i of S scaled by 1/g. With g = −1 the
    # diagonal L_ii changes sign (passive → "active"), the signature of a reversed sensor.
    L = np.linalg.inv(H).imag
    Lr = np.linalg.inv(channel_gain(H, 2, -1.0)).imag
    np.testing.assert_allclose(Lr[:, :, 2], -L[:, :, 2], rtol=1e-8, atol=1e-8 * np.abs(L).max())
    assert np.all(Lr[:, 2, 2] < 0) and np.all(L[:, 2, 2] > 0)
    # reciprocity broken exactly: H'_ij / H'_ji = g for i = 2
    np.testing.assert_allclose(Hg[:, 2, 0] / Hg[:, 0, 2], 1.3, rtol=1e-10)


def test_delay_inverts_keeps_magnitude_and_rotates_phase():
    s = _system()
    H = s.frf(F)
    tau = 1.7e-3
    Hd = channel_delay(H, F, 1, tau)
    np.testing.assert_allclose(channel_delay(Hd, F, 1, -tau), H, rtol=1e-13)
    np.testing.assert_allclose(np.abs(Hd), np.abs(H), rtol=1e-13)
    np.testing.assert_allclose(
        Hd[:, 1, :] / H[:, 1, :],
        np.broadcast_to(np.exp(-2j * np.pi * F * tau)[:, None], (F.size, 4)),
        rtol=1e-12,
    )
    np.testing.assert_allclose(Hd[:, 1, 3] / Hd[:, 3, 1], np.exp(-2j * np.pi * F * tau), rtol=1e-10)
    np.testing.assert_array_equal(np.delete(Hd, 1, axis=1), np.delete(H, 1, axis=1))


def test_delay_equals_time_shift_of_a_sampled_signal():
    # Independent truth: an integer-sample circular shift of a signal multiplies its DFT by
    # exp(-j 2π k n0 / N) = exp(-jω τ) with τ = n0/fs.
    rng = np.random.default_rng(1)
    N, fs, n0 = 256, 1000.0, 7
    x = rng.standard_normal(N)
    X, Xs = np.fft.rfft(x), np.fft.rfft(np.roll(x, n0))
    f = np.fft.rfftfreq(N, 1 / fs)[1:]
    H = np.broadcast_to(X[1:, None, None], (f.size, 1, 1)).astype(complex)
    np.testing.assert_allclose(
        channel_delay(H, f, 0, n0 / fs)[:, 0, 0], Xs[1:], rtol=1e-9, atol=1e-9 * np.abs(X).max()
    )


def test_channel_effects_broadcast_over_batch():
    H = _system().frf(F)
    Hb = np.stack([H, 3 * H])
    np.testing.assert_allclose(channel_gain(Hb, 1, 0.9)[1], channel_gain(3 * H, 1, 0.9))
    np.testing.assert_allclose(channel_delay(Hb, F, 1, 1e-3)[1], channel_delay(3 * H, F, 1, 1e-3))


# ---------------------------------------------------------------- incompleteness


def test_measured_subset_is_submatrix_of_full_inverse():
    s = random_system(7, 11)
    dofs = [5, 0, 3]
    full = np.linalg.inv(s.S(F))
    sub = measured_subset(s, dofs, F)
    np.testing.assert_allclose(sub, full[:, dofs][:, :, dofs], rtol=1e-10, atol=1e-12 * _scale(full))
    np.testing.assert_allclose(
        measured_subset(s, dofs, F, kind="mobility"),
        1j * (2 * np.pi * F)[:, None, None] * sub,
        rtol=1e-12,
    )


def test_measured_subset_validation():
    s = random_system(4, 1)
    with pytest.raises(ValueError, match="dofs"):
        measured_subset(s, [0, 0], F)
    with pytest.raises(ValueError, match="dofs"):
        measured_subset(s, [4], F)
    with pytest.raises(ValueError, match="kind"):
        measured_subset(s, [0], F, kind="velocity")
    with pytest.raises(TypeError, match="system"):
        measured_subset(s.M, [0], F)


def test_hidden_oscillator_equals_its_condensed_dynamic_stiffness():
    # Independent truth: an oscillator (m, k, c) on dof i exerts the dynamic stiffness
    # z(ω) = −ω² m (k + jωc) / (k + jωc − ω² m) there (its dof condensed out).
    s = _system()
    i, fa, m, zeta = 2, 60.0, 0.05, 0.02
    big = add_unmeasured_mode(s, i, fa, m, zeta)
    assert big.n == s.n + 1
    w = 2 * np.pi * F
    k, c = m * (2 * np.pi * fa) ** 2, 2 * zeta * m * 2 * np.pi * fa
    z = -(w**2) * m * (k + 1j * w * c) / (k + 1j * w * c - w**2 * m)
    S = s.S(F)
    S[:, i, i] += z
    truth = np.linalg.inv(S)
    np.testing.assert_allclose(
        measured_subset(big, range(s.n), F), truth, rtol=1e-9, atol=1e-12 * _scale(truth)
    )


def test_hidden_mode_is_an_extra_mode_the_measured_set_cannot_hold():
    s = _system()
    big = add_unmeasured_mode(s, 1, 45.0, 0.02, 0.01)
    fn, _ = big.modes()
    assert np.sum(np.abs(fn - 45.0) < 3.0) >= 1
    assert fn.size == s.n + 1


def test_add_unmeasured_mode_validation():
    s = _system()
    with pytest.raises(ValueError, match="dof"):
        add_unmeasured_mode(s, 9, 10.0, 0.1)
    with pytest.raises(ValueError, match="frequency_hz"):
        add_unmeasured_mode(s, 0, -1.0, 0.1)
    with pytest.raises(ValueError, match="mass"):
        add_unmeasured_mode(s, 0, 10.0, 0.0)


def test_effects_are_pure():
    H = _system().frf(F)
    before = H.copy()
    mass_loading(H, F, 0.1)
    mass_loading(H, F, 0.1, test="mimo")
    roving_sensor_mass(H, F, 0.1)
    channel_gain(H, 0, 2.0)
    channel_delay(H, F, 0, 1e-3)
    np.testing.assert_array_equal(H, before)


def test_unmeasured_mode_on_H_equals_the_larger_system():
    s = _system()
    big = add_unmeasured_mode(s, 3, 80.0, 0.04, 0.015)
    truth = measured_subset(big, range(s.n), F)
    got = unmeasured_mode(s.frf(F), F, 80.0, dof=3, mass=0.04, zeta=0.015)
    np.testing.assert_allclose(got, truth, rtol=1e-9, atol=1e-12 * _scale(truth))
    Hb = np.stack([s.frf(F)] * 2)
    np.testing.assert_allclose(
        unmeasured_mode(Hb, F, 80.0, dof=3, mass=0.04, zeta=0.015)[1], got, rtol=1e-12
    )
    assert np.abs(got - np.swapaxes(got, 1, 2)).max() < 1e-10 * _scale(got)


def test_add_dynamic_stiffness_equals_direct_model():
    s = _system()
    D2 = 0.5 * s.D
    truth = bd.System(s.M, s.K, s.C, s.D + D2).frf(F)
    np.testing.assert_allclose(
        add_dynamic_stiffness(s.frf(F), 1j * D2), truth, rtol=1e-9, atol=1e-12 * _scale(truth)
    )
    w = 2 * np.pi * F
    dL = 1e-3 * w[:, None, None] ** 1.5 * np.eye(s.n)  # frequency-dependent loss
    truth = np.linalg.inv(s.S(F) + 1j * dL)
    np.testing.assert_allclose(
        add_dynamic_stiffness(s.frf(F), 1j * dL), truth, rtol=1e-9, atol=1e-12 * _scale(truth)
    )
    with pytest.raises(ValueError, match="delta_S"):
        add_dynamic_stiffness(s.frf(F), np.eye(3))
    with pytest.raises(ValueError, match="delta_S"):
        add_dynamic_stiffness(s.frf(F), np.full((4, 4), np.nan))
