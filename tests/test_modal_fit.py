"""bayesdsm.modal: the variable-projection fit, mass normalisation and synthesis.

Exact recovery on data of the model class (noise-free: the least-squares optimum is the
truth), the mass-normalised modes of a known M-normalised system, and a roving-hammer row
simulated in the time domain by ``bayesdsm.testsim`` and decimated as a DAQ does.
"""

import numpy as np
import pytest
import scipy.linalg as sla

import bayesdsm as bd
import bayesdsm.modal as bm
from bayesdsm.testsim import acquire

FR = np.array([40.0, 90.0, 150.0])
ZETA = np.array([0.01, 0.004, 0.02])
PSI = np.array([[1.0, -0.5, 2.0, 0.7], [0.3, 0.8, -1.0, 0.2], [-0.4, 0.6, 0.5, 1.1]])
LOWER = np.array([2e-3, -1e-3, 5e-4, 0.0])  # 1/kg: receptance -lower/w^2
UPPER = np.array([1e-7, 3e-8, -2e-8, 5e-8])  # m/N


def _row(f, kind="receptance"):
    """A row of 4 elements of 3 real modes with lower and upper residuals (the fit's model)."""
    w = 2 * np.pi * f
    D = bm.modal_terms(FR, ZETA, f)
    H = D @ PSI - LOWER[None] / (w**2)[:, None] + UPPER[None]
    return H * ((1j * w) ** {"receptance": 0, "mobility": 1, "accelerance": 2}[kind])[:, None]


@pytest.mark.parametrize("kind", ["receptance", "mobility", "accelerance"])
def test_fit_modes_exact_on_its_own_model(kind):
    f = np.arange(5.0, 250.0, 0.5)
    H = _row(f, kind)
    f0 = bm.peaks(H, f)
    assert f0.size == 3 and np.all(np.abs(f0 - FR) <= 1.0)
    fit = bm.fit_modes(H, f, f0, kind=kind, max_nfev=200)
    np.testing.assert_allclose(fit.natural_hz, FR, rtol=1e-10)
    np.testing.assert_allclose(fit.zeta, ZETA, rtol=1e-8)
    np.testing.assert_allclose(fit.residues, PSI, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fit.lower, LOWER, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fit.upper, UPPER, rtol=0, atol=1e-14)
    assert fit.rel_residual < 1e-10
    np.testing.assert_allclose(fit.response(f), H, rtol=0, atol=1e-9 * np.abs(H).max())
    # the pole-residue form of the same model: A/(jw - lam) + conj(A)/(jw - conj(lam))
    lam = fit.poles
    A = fit.residues / (2j * lam.imag)[:, None]
    jw = 2j * np.pi * f[:, None]
    pr = sum(A[r] / (jw - lam[r]) + A[r].conj() / (jw - lam[r].conj()) for r in range(3))
    np.testing.assert_allclose(
        pr, bm.modal_terms(fit.natural_hz, fit.zeta, f) @ fit.residues, rtol=1e-10
    )


def test_fit_modes_row_as_matrix_and_kind_invariance():
    # a (n_freq, 1, n) row gives residues (n_modes, 1, n); the 1/RMS|H| line weights make
    # the weighted problem the same in every kind, so the fits agree to rounding
    f = np.arange(5.0, 250.0, 0.5)
    Hr, Ha = _row(f), _row(f, "accelerance")
    f0 = bm.peaks(Hr, f)
    fit3 = bm.fit_modes(Hr[:, None, :], f, f0, max_nfev=200)
    assert fit3.residues.shape == (3, 1, 4) and fit3.lower.shape == (1, 4)
    fa = bm.fit_modes(Ha, f, f0, kind="accelerance", max_nfev=200)
    np.testing.assert_allclose(fit3.natural_hz, fa.natural_hz, rtol=1e-12)
    np.testing.assert_allclose(fit3.residues[:, 0], fa.residues, rtol=0, atol=1e-10)
    # a (1, n) row normalises like the same row given as (n,)
    np.testing.assert_allclose(
        bm.mass_normalise(fit3, 2).shapes, bm.mass_normalise(fa, 2).shapes, rtol=0, atol=1e-9
    )


def _mass_normalised_modes(s, drive):
    lam, V = sla.eigh(s.K, s.M)  # V.T M V = I
    return np.sqrt(lam) / (2 * np.pi), (V * np.sign(V[drive])).T


def test_mass_normalise_recovers_the_modes_of_an_m_normalised_system():
    # seed_4dof: modal damping, so H = sum_r phi_r phi_r^T / (W_r^2 - w^2 + 2j zeta W_r w)
    # exactly; its row at dof 1 normalised at the driving point H(1,1) gives the
    # M-normalised shapes (sign: phi(drive) > 0) and the poles.
    s = bd.seed_4dof()
    f = np.arange(1.0, 150.0, 0.25)
    H = s.frf(f)[:, 1, :]
    fit = bm.fit_modes(H, f, bm.peaks(H, f), max_nfev=200)
    fn, phi = _mass_normalised_modes(s, 1)
    np.testing.assert_allclose(fit.natural_hz, fn, rtol=1e-10)
    np.testing.assert_allclose(fit.zeta, 0.02, rtol=1e-8)
    model = bm.mass_normalise(fit, "b", points=("a", "b", "c", "d"))
    assert model.scalable.all() and model.points == ("a", "b", "c", "d")
    np.testing.assert_allclose(model.shapes, phi, rtol=0, atol=1e-8)
    # every element of the matrix, not only the measured row, from the one row
    np.testing.assert_allclose(bm.synthesise(model, f), s.frf(f), rtol=0, atol=1e-8 * np.abs(H).max())
    Ha = bm.synthesise(model, f, ["d"], ["a", "c"], kind="accelerance")
    np.testing.assert_allclose(Ha, s.frf(f, "accelerance")[:, [3]][:, :, [0, 2]], rtol=1e-7)


def test_mass_normalise_marks_a_mode_the_drive_does_not_see():
    f = np.arange(5.0, 250.0, 0.5)
    fit = bm.fit_modes(_row(f), f, bm.peaks(_row(f), f), max_nfev=200)
    model = bm.mass_normalise(fit, 1)  # psi(drive=1) = -0.5, 0.8, 0.6: mode 0 not positive
    assert model.scalable.tolist() == [False, True, True]
    assert np.all(model.shapes[0] == 0)
    np.testing.assert_allclose(model.shapes[1] ** 2 * 0.8, PSI[1] ** 2, rtol=1e-8)


def test_row_simulated_in_the_time_domain():
    # Roving hammer on seed_4dof (accelerometer at dof 1), simulated at 4096 Hz and
    # decimated by 8 with the zero-phase FIR anti-alias filter of a DAQ, force and
    # response alike (testsim.acquire); records of 16 s let the response decay (no
    # leakage), rect window. Seeded sensor noise of 1e-3 of the response RMS.
    # Tolerances: without noise the estimate differs from the continuous FRF by the
    # sampling of the simulation
    # (2e-3 of |A|max; fitted frequencies within 6e-6, zeta within 5e-5, shapes 9e-4 of
    # max|phi|); the noise adds up to 2e-4 to zeta and 2e-3 to the shapes over seeds 1-3
    # and 7. The bounds are 3-5 times those.
    s = bd.seed_4dof()
    est = acquire(
        s,
        test="impact",
        fs=512.0,
        oversample=8,
        nperseg=8192,
        n_averages=1,
        outputs=[1],
        window="rect",
        duration=2e-3,
        output_noise=1e-3,
        seed=7,
    )
    k = (est.freqs >= 2) & (est.freqs <= 150)
    f, A = est.freqs[k], est.H[k, 0, :]
    fit = bm.fit_modes(A, f, bm.peaks(A, f), kind="accelerance", max_nfev=100)
    fn, phi = _mass_normalised_modes(s, 1)
    np.testing.assert_allclose(fit.natural_hz, fn, rtol=2e-5)
    np.testing.assert_allclose(fit.zeta, 0.02, rtol=1e-3)
    model = bm.mass_normalise(fit, 1)
    np.testing.assert_allclose(model.shapes, phi, rtol=0, atol=1e-2 * np.abs(phi).max())


def test_validation_names_the_argument():
    f = np.arange(5.0, 250.0, 0.5)
    H = _row(f)
    with pytest.raises(ValueError, match="H must have shape"):
        bm.fit_modes(H[:, 0], f, [40.0])
    with pytest.raises(ValueError, match="freqs"):
        bm.fit_modes(H, f[:-1], [40.0])
    with pytest.raises(ValueError, match="kind"):
        bm.fit_modes(H, f, [40.0], kind="velocity")
    with pytest.raises(ValueError, match="initial_hz"):
        bm.fit_modes(H, f, [90.0, 40.0])
    with pytest.raises(ValueError, match="initial_hz"):
        bm.fit_modes(H, f, [400.0])
    with pytest.raises(ValueError, match="max_nfev"):
        bm.fit_modes(H, f, [40.0], max_nfev=0)
    with pytest.raises(TypeError, match="fit must be a ModalFit"):
        bm.mass_normalise({"psi": PSI}, 0)
    fit = bm.fit_modes(H, f, [40.0, 90.0, 150.0], max_nfev=5)
    with pytest.raises(ValueError, match="drive must be one of"):
        bm.mass_normalise(fit, 9, points=(1, 2, 3, 4))
    with pytest.raises(ValueError, match="drive must be in"):
        bm.mass_normalise(fit, 4)
    with pytest.raises(ValueError, match="shapes must have one row per mode"):
        bm.ModalModel(FR, ZETA, np.ones((2, 4)))
    with pytest.raises(ValueError, match="points must name"):
        bm.ModalModel(FR, ZETA, np.ones((3, 4)), points=(1, 1, 2, 3))


def test_fit_modes_refine_adds_the_mode_the_starts_missed():
    """refine=True: a mode missing from initial_hz is started at the residual's peak.

    Data of the model class with three modes; the fit is started from two of them. Without
    refine the 150 Hz mode stays unexplained (a residual near 100 %); with it the three true
    poles and residues are recovered exactly (the least-squares optimum is the truth).
    """
    f = np.arange(5.0, 250.0, 0.5)
    H = _row(f)
    plain = bm.fit_modes(H, f, FR[:2], max_nfev=200)
    assert plain.natural_hz.size == 2 and plain.rel_residual > 0.1
    fit = bm.fit_modes(H, f, FR[:2], max_nfev=200, refine=True)
    np.testing.assert_allclose(fit.natural_hz, FR, rtol=1e-8)
    np.testing.assert_allclose(fit.residues, PSI, rtol=0, atol=1e-6)
    # refine changes nothing where the starts were complete
    full = bm.fit_modes(H, f, bm.peaks(H, f), max_nfev=200, refine=True)
    np.testing.assert_allclose(full.natural_hz, FR, rtol=1e-10)
