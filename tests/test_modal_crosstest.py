"""bayesdsm.modal cross-test prediction and Hann-window bias.

The prediction against closed forms (a stiffness at the drive moves one mode's Ω² by
k φ², exactly) and a per-mode sum written out here; its analytic Jacobian against central
differences; the least-squares fit recovering known parameters from noise-free data; the
leakage bias only broadening a peak.
"""

import numpy as np
import pytest

import bayesdsm.modal as bm

KEYS = bm.CROSSTEST_PARAMS


def _model(rng, points=(1, 2, 3, 4)):
    fr, zeta = np.array([40.0, 120.0, 250.0]), np.array([0.01, 0.004, 0.003])
    return bm.ModalModel(fr, zeta, rng.normal(size=(3, len(points))), points=points)


def _by_mode(model, f, p, drive, fixed, hanning=None):
    """The module docstring's perturbed poles, summed mode by mode (accelerance)."""
    m_d, k_d, c_d, m_s, gain, shift = p
    w = 2 * np.pi * f
    d, s = model.points.index(drive), model.points.index(fixed)
    out = np.zeros((f.size, model.n_points), complex)
    for r in range(model.natural_hz.size):
        ph = model.shapes[r]
        W2 = (2 * np.pi * model.natural_hz[r]) ** 2
        W2j = W2 * (1 - m_d * ph[d] ** 2 - m_s * (ph**2 - ph[s] ** 2)) + k_d * ph[d] ** 2
        sig = model.sigma[r] - shift + 0.5 * c_d * ph[d] ** 2
        if hanning is not None:
            sig = np.interp(max(sig, hanning[0][0]), *hanning)
        out += (
            -(w[:, None] ** 2) * ph[d] * ph[None] / (W2j[None] - w[:, None] ** 2 + 2j * sig * w[:, None])
        )
    return gain * out


def test_predict_column_first_order_shift():
    # one mode, phi = 1 at the drive: a stiffness k moves W² by k phi², exactly (one mode)
    f = np.arange(1.0, 100.0)
    model = bm.ModalModel(np.array([40.0]), np.array([0.01]), np.array([[1.0, 0.5]]), points=(2, 3))
    k = 2e3
    got = bm.predict_column(model, f, drive=2, fixed=3, k_drive=k, kind="accelerance")
    W2 = (2 * np.pi * 40.0) ** 2 + k
    w = 2 * np.pi * f
    D = 1 / (W2 - w**2 + 2j * model.sigma[0] * w)
    want = -(w**2)[:, None] * D[:, None] * np.array([1.0, 0.5])[None]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # receptance is accelerance / (-w^2), and the neutral parameters give the modal synthesis
    rec = bm.predict_column(model, f, drive=2, fixed=3, k_drive=k)
    np.testing.assert_allclose(rec, want / -(w**2)[:, None], rtol=1e-12)
    np.testing.assert_allclose(
        bm.predict_column(model, f, drive=3, fixed=3),
        bm.synthesise(model, f, cols=[3])[:, :, 0],
        rtol=1e-12,
    )


def test_predict_column_jac_matches_the_mode_sum_and_finite_differences(rng):
    f = np.arange(5.0, 300.0)
    model = _model(rng)
    p = np.array([0.01, 2e4, 3.0, 0.002, 0.9, 0.4])

    def col(q, h):
        kw = dict(zip(KEYS, q, strict=True))
        return bm.predict_column(model, f, drive=2, fixed=3, hanning=h, kind="accelerance", **kw)

    for h in (None, bm.hanning_table(1.0)):
        P, J = bm.predict_column_jac(model, f, p, drive=2, fixed=3, hanning=h, kind="accelerance")
        np.testing.assert_allclose(
            P, _by_mode(model, f, p, 2, 3, h), rtol=0, atol=1e-12 * np.abs(P).max()
        )
        np.testing.assert_allclose(P, col(p, h), rtol=0, atol=1e-12 * np.abs(P).max())
        for i in range(6):
            # central differences, relative step 1e-6: truncation ~ 1e-12, rounding ~ 1e-10
            # of the column's scale; 1e-6 leaves room for the curvature of sharp peaks
            e = np.zeros(6)
            e[i] = 1e-6 * abs(p[i])
            fd = (col(p + e, h) - col(p - e, h)) / (2 * e[i])
            np.testing.assert_allclose(J[i], fd, rtol=0, atol=1e-6 * np.abs(fd).max())


def test_fit_column_recovers_known_parameters(rng):
    # noise-free data of the prediction itself: the least-squares optimum is the truth
    f = np.arange(5.0, 300.0)
    model = _model(rng)
    true = np.array([0.01, 2e4, 3.0, 0.002, 0.9, 0.4])
    H = bm.predict_column_jac(model, f, true, drive=2, fixed=3, kind="accelerance")[0]
    wt = 1 / np.sqrt(np.mean(np.abs(H) ** 2, axis=1))
    lo, hi = np.array([-0.1, -1e5, 0, 0, 0.3, -5]), np.array([0.5, 1e6, 200, 0.05, 3, 5])
    xs = np.array([1e-3, 1e3, 1.0, 1e-3, 0.1, 0.3])
    start = np.array([0.0, 0.0, 0.1, 1e-3, 1.0, 0.4])
    sol = bm.fit_column(
        model,
        f,
        H,
        wt,
        start,
        drive=2,
        fixed=3,
        bounds=(lo, hi),
        x_scale=xs,
        kind="accelerance",
        max_nfev=200,
    )
    np.testing.assert_allclose(sol.x, true, rtol=1e-6)
    # the shift held at its value, one element left out: the same optimum
    keep = np.arange(4) != 1
    sol = bm.fit_column(
        model, f, H, wt, np.r_[start[:5], true[5]], drive=2, fixed=3, bounds=(lo, hi), x_scale=xs,
        free=np.arange(6) < 5, keep=keep, kind="accelerance", max_nfev=200,
    )  # fmt: skip
    np.testing.assert_allclose(sol.x, true[:5], rtol=1e-6)


def test_hanning_leakage_only_broadens():
    sig, app = bm.hanning_table(1.0)
    # leakage convolves the FRF with a positive kernel: a peak can only get wider
    assert np.all(app >= sig * (1 - 1e-3))
    assert np.all(np.diff(app) > 0)
    # a mode whose half-power bandwidth (sigma/pi = 64 Hz) dwarfs the 1 Hz kernel is unbiased
    # to within the kernel's second moment relative to the bandwidth (< 1 %)
    assert app[sig > 200][0] == pytest.approx(sig[sig > 200][0], rel=0.01)
    # the kernel is the normalised power of the window; the line spacing 1/T sets its width
    nu, K = bm.hanning_kernel(2.0)
    assert K.sum() == pytest.approx(1.0) and np.allclose(K, K[::-1])
    assert nu[-1] == pytest.approx(3 / 2.0)


def test_local_poles_exact_for_one_mode():
    # the Levy equation A (W² + 2jσω) + ω²ψ = A ω² holds exactly for one mode without residuals
    f = np.arange(30.0, 50.0, 0.5)
    w = 2 * np.pi * f
    A = -(w**2)[:, None] * bm.modal_terms([40.0], [0.01], f) @ np.array([[1.0, -2.0]])
    np.testing.assert_allclose(bm.local_poles(A, f, 40.0), 40.0, rtol=1e-10)
    at, height = bm.parabolic_peaks(A[:, 0], f, [40.0])
    assert abs(at[0] - 40.0) < 0.05 and height[0] == pytest.approx(np.abs(A[:, 0]).max(), rel=0.05)


def test_pair_modes():
    assert bm.pair_modes([10.0, 50.0, 100.0], [10.2, 99.0, 300.0]) == [(0, 0), (2, 1)]


def test_validation_names_the_argument(rng):
    model = _model(rng)
    f = np.arange(5.0, 300.0)
    with pytest.raises(ValueError, match="drive must be one of"):
        bm.predict_column(model, f, drive=7, fixed=3)
    with pytest.raises(ValueError, match="kind"):
        bm.predict_column(model, f, drive=2, fixed=3, kind="strain")
    with pytest.raises(ValueError, match="p must have shape"):
        bm.predict_column_jac(model, f, np.zeros(5), drive=2, fixed=3)
    with pytest.raises(ValueError, match="hanning"):
        bm.predict_column(model, f, drive=2, fixed=3, hanning=(np.ones(3), np.ones(3)))
    with pytest.raises(TypeError, match="model must be a ModalModel"):
        bm.predict_column({"phi": 1}, f, drive=2, fixed=3)
    with pytest.raises(ValueError, match="record_s"):
        bm.hanning_table(0.0)


def test_roving_sensor_mass_against_the_exact_structural_modification():
    """The roving-mass model (first-order pole shift, shapes kept) against an exact one.

    Independent computation: a mass ``m`` moved from the fixed point ``s`` (first test)
    to the response point ``j`` (second test) changes the dynamic stiffness by
    ``ΔZ = −ω² m (e_j e_jᵀ − e_s e_sᵀ)``; for any FRF matrix ``H`` of the points,
    ``H' = H − H_{:,u} D (I + H_{uu} D)⁻¹ H_{u,:}`` with ``u = (j, s)``, ``D = ΔZ_uu``
    (Woodbury), exact. The model must carry most of the change it makes (bound: its
    error ≤ 15 % of the change, for ``m φ² ≤ 0.02`` and ζ = 1 %: the neglected shape change
    is first order in ``m φ²`` off resonance, the pole error second order).
    """
    fr, z = np.array([20.0, 55.0, 110.0]), np.full(3, 0.01)
    phi = np.array([[0.8, 0.5, -0.3], [0.6, -0.7, 0.4], [0.3, 0.6, 0.9]])  # (modes, points)
    model = bm.ModalModel(fr, z, phi, points=("d", "s", "j"))
    f = np.linspace(5.0, 150.0, 2901)
    w = 2 * np.pi * f
    W = 2 * np.pi * fr
    H = np.einsum("ra,rb,fr->fab", phi, phi, 1 / (W**2 - w[:, None] ** 2 + 2j * z * W * w[:, None]))
    m = 0.02
    u = [2, 1]
    D = -(w**2)[:, None, None] * np.diag([m, -m])[None]
    inner = np.linalg.inv(np.eye(2)[None] + H[:, u][:, :, u] @ D)
    Hx = H - H[:, :, u] @ D @ inner @ H[:, u, :]
    exact, base = Hx[:, 2, 0], H[:, 2, 0]
    pred = bm.predict_column(model, f, drive="d", fixed="s", kind="receptance", m_sensor=m)[:, 2]
    change = np.linalg.norm(exact - base)
    assert np.linalg.norm(pred - exact) < 0.15 * change
    # and the change is not negligible (the check has something to check)
    assert change > 0.05 * np.linalg.norm(base)
