"""Tests of bayesdsm.modal.pole_residue and the seed's Eq. 13 (conventional damping)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import bayesdsm
from bayesdsm.modal import PoleResidue, conventional_damping, conventional_from_frf, pole_residue
from bayesdsm.systems import chain, modal_damping, proportional_damping, random_system

#: Relative accuracy of the pole–residue sum against a direct solve (cond(V) ~ 10-100
#: for these systems, so ~1e-14; 1e-10 leaves four digits of margin).
RECON = 1e-10


def _lines(s, n_freq=200):
    top = 1.5 * s.natural_frequencies().max()
    return 2 * np.pi * np.linspace(0.02 * top, top, n_freq)


def _direct(w, M, K, C=None, D=None):
    L = np.zeros_like(K) if C is None else w[:, None, None] * C
    if D is not None:
        L = L + D
    return np.linalg.inv(K - (w**2)[:, None, None] * M + 1j * L)


def _rel(A, B):
    """Largest over lines of ‖A − B‖_F / ‖B‖_F."""
    return float(np.max(np.linalg.norm(A - B, axis=(-2, -1)) / np.linalg.norm(B, axis=(-2, -1))))


def _positive(pr):
    lam = pr.poles[pr.poles.imag > 0]
    return lam[np.argsort(np.abs(lam))]


# --- the decomposition ----------------------------------------------------------------
@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("parts", [("C",), ("D",), ("C", "D")])
def test_pole_residue_sum_is_the_receptance_of_a_nonproportional_system(seed, parts):
    s = random_system(2 + seed, seed=seed, nonproportional=1.0)
    C = s.C if "C" in parts else None
    D = 0.02 * s.K + 0.01 * s.C * s.natural_frequencies().mean() if "D" in parts else None
    w = _lines(s)
    pr = pole_residue(s.M, s.K, C, D)
    assert pr.poles.shape == (2 * s.n,) and pr.residues.shape == (2 * s.n, s.n, s.n)
    H = np.einsum("kr,rij->kij", 1.0 / (1j * w[:, None] - pr.poles), pr.residues)
    assert _rel(H, _direct(w, s.M, s.K, C, D)) < RECON
    assert _rel(pr.frf(w), _direct(w, s.M, s.K, C, D)) < RECON
    # Mobility and accelerance: powers of jω.
    np.testing.assert_allclose(pr.frf(w, 2), -(w**2)[:, None, None] * pr.frf(w), rtol=1e-12)


def test_poles_of_a_proportionally_damped_system_are_the_textbook_ones():
    M, K = chain([1.0, 2.0, 1.5, 0.7], [1e5, 2e5, 1.5e5, 1e5])
    alpha, beta = 3.0, 2e-4
    Om = np.sqrt(sla.eigh(K, M, eigvals_only=True))
    zeta = alpha / (2 * Om) + beta * Om / 2
    truth = -zeta * Om + 1j * Om * np.sqrt(1 - zeta**2)
    pr = pole_residue(M, K, proportional_damping(M, K, alpha, beta))
    np.testing.assert_allclose(_positive(pr), truth, rtol=1e-12)
    np.testing.assert_allclose(
        np.sort_complex(pr.poles), np.sort_complex(np.r_[truth, truth.conj()]), rtol=1e-12
    )


@pytest.mark.parametrize("parts", [("C",), ("D",), ("C", "D")])
def test_residues_are_symmetric_reciprocity(parts):
    s = random_system(5, seed=11, nonproportional=1.0)
    pr = pole_residue(s.M, s.K, s.C if "C" in parts else None, 0.03 * s.K if "D" in parts else None)
    R = pr.residues
    scale = np.abs(R).max(axis=(-2, -1), keepdims=True)
    np.testing.assert_allclose(R / scale, np.swapaxes(R, -1, -2) / scale, rtol=0, atol=1e-11)


def test_viscous_residues_sum_to_zero_and_give_the_inverse_mass():
    # h(0⁺) = 0 for the displacement and the acceleration's direct term is M⁻¹.
    s = random_system(4, seed=3)
    pr = pole_residue(s.M, s.K, s.C)
    scale = np.abs(pr.residues).max()
    np.testing.assert_allclose(pr.residues.sum(axis=0), 0, atol=1e-12 * scale)
    Mi = np.linalg.inv(s.M)
    np.testing.assert_allclose(pr.direct(2), Mi, rtol=0, atol=1e-10 * np.abs(Mi).max())
    np.testing.assert_array_equal(pr.direct(1), 0)


def test_without_viscous_damping_the_poles_come_in_documented_pairs():
    s = random_system(4, seed=5)
    pr = pole_residue(s.M, s.K, None, 0.02 * s.K)
    n = s.n
    assert pr.paired
    np.testing.assert_array_equal(pr.poles[n:], -pr.poles[:n])
    np.testing.assert_array_equal(pr.left[n:], pr.left[:n])
    np.testing.assert_array_equal(pr.right[n:], -pr.right[:n])
    # Structural damping: one pole of each pair is stable, the other its mirror image.
    assert np.all(pr.poles[:n].real < 0) and np.all(pr.poles[:n].imag > 0)
    assert not pole_residue(s.M, s.K, s.C).paired


def _free_free(dashpots):
    M, K = chain([1.0, 2.0, 0.5, 1.5, 1.0], [1e5, 2e5, 1.5e5, 1e5], grounded=(False, False))
    _, C = chain(np.ones(5), dashpots, grounded=(False, False))  # dashpots between masses
    return M, K, C


def test_free_free_chain_rigid_body_mode_is_split_off_exactly():
    M, K, C = _free_free([3.0, 0.5, 8.0, 1.0])  # non-proportional, C·1 = 0
    w = 2 * np.pi * np.linspace(1.0, 200.0, 300)
    pr = pole_residue(M, K, C, rigid_tol=1e-9)
    assert pr.n_rigid == 1 and pr.poles.shape == (8,)
    ones = np.ones(5)
    np.testing.assert_allclose(pr.rigid, np.outer(ones, ones) / np.trace(M), rtol=1e-12)
    assert _rel(pr.frf(w), _direct(w, M, K, C)) < RECON
    np.testing.assert_allclose(pr.direct(2), np.linalg.inv(M), rtol=0, atol=1e-10)
    np.testing.assert_allclose(pr.residues.sum(axis=0), 0, atol=1e-12 * np.abs(pr.residues).max())
    # Without the split the double zero pole is (nearly) defective: still a valid sum,
    # at a lower accuracy (the synthesis path, tested in test_posterior).
    assert _rel(pole_residue(M, K, C).frf(w), _direct(w, M, K, C)) < 1e-6


def test_rigid_body_split_refuses_a_damped_rigid_body_mode():
    M, K, C = _free_free([3.0, 0.5, 8.0, 1.0])
    with pytest.raises(ValueError, match="rigid-body mode that C damps"):
        pole_residue(M, K, C + 0.1 * np.eye(5), rigid_tol=1e-9)


def test_structural_damping_only_with_an_exact_rigid_body_mode():
    # A free mass beside a grounded one: M⁻¹K' has μ = 0 exactly, which has no pole pair
    # ±j√μ (its residues would be 1/0) and goes to the rigid-body term P/s² instead.
    M, K, D = np.diag([1.0, 2.0]), np.diag([0.0, 1e4]), np.diag([0.0, 200.0])
    pr = pole_residue(M, K, None, D)
    assert pr.n_rigid == 1 and np.all(np.isfinite(pr.residues))
    np.testing.assert_allclose(pr.rigid, np.diag([1.0, 0.0]), atol=1e-15)
    w = 2 * np.pi * np.linspace(1.0, 50.0, 100)
    assert _rel(pr.frf(w), _direct(w, M, K, None, D)) < RECON


def test_batched_call_equals_the_per_set_calls():
    systems = [random_system(4, seed=k, nonproportional=1.0) for k in range(6)]
    M, K, C = (np.stack([getattr(s, a) for s in systems]).reshape(2, 3, 4, 4) for a in "MKC")
    D = 0.01 * K
    for kw in ({"C": C}, {"D": D}, {"C": C, "D": D}):
        batch = pole_residue(M, K, **kw)
        assert batch.poles.shape == (2, 3, 8) and batch.residues.shape == (2, 3, 8, 4, 4)
        for i in np.ndindex(2, 3):
            one = pole_residue(M[i], K[i], **{k: v[i] for k, v in kw.items()})
            np.testing.assert_allclose(batch.poles[i], one.poles, rtol=1e-13)
            np.testing.assert_allclose(batch.residues[i], one.residues, rtol=1e-12, atol=1e-15)
    # The rigid-body split, batched over free-free chains with different dashpots.
    sets = [_free_free(d) for d in ([3.0, 0.5, 8.0, 1.0], [1.0, 2.0, 1.0, 4.0])]
    Mb, Kb, Cb = (np.stack(x) for x in zip(*sets, strict=True))
    batch = pole_residue(Mb, Kb, Cb, rigid_tol=1e-9)
    w = 2 * np.pi * np.linspace(1.0, 200.0, 50)
    for i, (Mi, Ki, Ci) in enumerate(sets):
        one = pole_residue(Mi, Ki, Ci, rigid_tol=1e-9)
        np.testing.assert_allclose(batch.frf(w)[i], one.frf(w), rtol=1e-11, atol=0)


def test_max_cond_flags_a_critically_damped_mode():
    M, K = np.eye(1), np.full((1, 1), 4.0)
    with pytest.raises(ValueError, match="defective"):
        pole_residue(M, K, np.full((1, 1), 4.0), max_cond=1e10)  # c = 2√(km)
    assert isinstance(pole_residue(M, K, np.full((1, 1), 1.0), max_cond=1e10), PoleResidue)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="M and K"):
        pole_residue(np.eye(3), np.eye(2))
    with pytest.raises(ValueError, match="C must have the shape"):
        pole_residue(np.eye(3), np.eye(3), np.eye(2))


# --- Eq. 13: the conventional damping matrix ------------------------------------------
def _exact_zeta(M, K, C):
    return -_positive(pole_residue(M, K, C)).real / np.abs(_positive(pole_residue(M, K, C)))


def test_eq13_is_exact_for_a_proportionally_damped_system():
    M, K = chain([1.0, 2.0, 1.5, 0.7], [1e5, 2e5, 1.5e5, 1e5])
    alpha, beta = 3.0, 2e-4
    C = proportional_damping(M, K, alpha, beta)
    Om = np.sqrt(sla.eigh(K, M, eigvals_only=True))
    zeta = alpha / (2 * Om) + beta * Om / 2  # exact modal parameters
    rel = np.linalg.norm(conventional_damping(M, K, zeta) - C) / np.linalg.norm(C)
    assert rel < 1e-10
    # Given (arbitrarily scaled) shapes and frequencies: Eq. 13 is scale-invariant.
    _, Phi = sla.eigh(K, M)
    got = conventional_damping(M, K, zeta, freqs_hz=Om / (2 * np.pi), shapes=Phi * [3.0, -0.2, 7.0, 1.1])
    assert np.linalg.norm(got - C) / np.linalg.norm(C) < 1e-10
    # The damping ratios of the exact poles are the same parameters.
    assert (
        np.linalg.norm(conventional_damping(M, K, _exact_zeta(M, K, C)) - C) / np.linalg.norm(C) < 1e-10
    )


def test_eq13_is_modal_damping():
    M, K = chain([1.0, 2.0, 1.5], [1e5, 2e5, 1.5e5])
    zeta = np.array([0.01, 0.03, 0.02])
    np.testing.assert_allclose(conventional_damping(M, K, zeta), modal_damping(M, K, zeta), rtol=1e-12)


def test_eq13_drops_exactly_the_off_diagonal_modal_damping():
    # With exact modal parameters, Eq. 13 keeps the diagonal of Φᵀ C Φ (mass-normalised
    # Φ) to first order in the damping: C − C₁₃ = MΦ offdiag(ΦᵀCΦ) ΦᵀM + O(ζ²).
    s = random_system(4, seed=2, nonproportional=1.0)
    _, Phi = sla.eigh(s.K, s.M)
    Cm = Phi.T @ s.C @ Phi
    diag = s.M @ Phi @ np.diag(np.diag(Cm)) @ Phi.T @ s.M
    Om = np.sqrt(sla.eigh(s.K, s.M, eigvals_only=True))
    np.testing.assert_allclose(conventional_damping(s.M, s.K, np.diag(Cm) / (2 * Om)), diag, rtol=1e-10)
    got = conventional_damping(s.M, s.K, _exact_zeta(s.M, s.K, s.C))
    zmax = np.max(np.diag(Cm) / (2 * Om))
    assert np.linalg.norm(got - diag) <= 10 * zmax**2 * np.linalg.norm(s.C) / zmax


def test_eq13_is_biased_for_strongly_nonproportional_damping():
    # One dashpot at the free end of a fixed-free chain: far from proportional.
    M, K = chain([1.0] * 4, [1e5] * 4)
    C = np.zeros((4, 4))
    C[3, 3] = 20.0
    got = conventional_damping(M, K, _exact_zeta(M, K, C))
    assert np.linalg.norm(got - C) / np.linalg.norm(C) > 0.01


def test_eq13_error_on_random_4dof_systems_matches_the_issue_statement():
    # Issue 12 states, for Eq. 13 in its best case (exact modal parameters) on random
    # 4-dof systems: 7-23 % error, median 12.5 %. Relative Frobenius error of C on 50
    # seeded random_system(4) (modal damping 1-5 % plus local dashpots of half its
    # trace); the median must lie in the stated range, and every error above 1 %.
    err = []
    for seed in range(50):
        s = random_system(4, seed=seed)
        got = conventional_damping(s.M, s.K, _exact_zeta(s.M, s.K, s.C))
        err.append(np.linalg.norm(got - s.C) / np.linalg.norm(s.C))
    assert 0.07 <= np.median(err) <= 0.23
    assert min(err) > 0.01


def test_eq13_from_an_exact_frf_uses_the_dsm_matrices_and_the_fit_poles():
    s = random_system(4, seed=7)
    f = np.linspace(1.0, 1.5 * s.natural_frequencies().max(), 300)
    H = s.frf(f)
    want = conventional_damping(s.M, s.K, _exact_zeta(s.M, s.K, s.C))
    scale = np.linalg.norm(want)
    assert np.linalg.norm(conventional_from_frf(H, f) - want) < 1e-8 * scale
    assert (
        np.linalg.norm(conventional_from_frf(H, f, poles=_positive(pole_residue(s.M, s.K, s.C))) - want)
        < 1e-8 * scale
    )
    mob = conventional_from_frf(2j * np.pi * f[:, None, None] * H, f, kind="mobility")
    assert np.linalg.norm(mob - want) < 1e-8 * scale


def test_eq13_from_frf_with_unidentified_rigid_body_mode():
    # The seed's Table 5 situation: a free-free structure whose rigid-body mode a modal
    # analysis cannot give; it gets ξ = 0.01 and Ω ≈ 0, so it adds (almost) nothing.
    s = bayesdsm.seed_6dof()
    f = np.linspace(1.0, 150.0, 300)
    elastic = _positive(pole_residue(s.M, s.K, s.C, rigid_tol=1e-9))
    got = conventional_from_frf(s.frf(f), f, poles=elastic)
    assert np.linalg.norm(got - s.C) / np.linalg.norm(s.C) < 1e-4  # proportional: C = cK


def test_eq13_bad_input_is_named():
    M, K = chain([1.0, 2.0], [1e5, 2e5])
    with pytest.raises(ValueError, match="zeta"):
        conventional_damping(M, K, [0.01])
    with pytest.raises(ValueError, match="shapes"):
        conventional_damping(M, K, [0.01, 0.02], shapes=np.eye(2) * (1 + 1j))
    with pytest.raises(ValueError, match="K must"):
        conventional_damping(M, np.eye(3), [0.01, 0.02])
    with pytest.raises(ValueError, match="poles"):
        conventional_from_frf(
            bayesdsm.System(M, K, 0.01 * K).frf(np.linspace(1, 90, 50)),
            np.linspace(1, 90, 50),
            poles=[0, 0, 0],
        )


def test_synthesis_falls_back_to_the_solve_for_an_exact_rigid_body_mode_without_c():
    # posterior.synthesis uses the paired form for structural damping; an exactly zero μ
    # (no pole pair) goes to its direct solve, which gives the same receptance.
    from bayesdsm.posterior.synthesis import receptance

    M, K, D = np.diag([1.0, 2.0]), np.diag([0.0, 1e4]), np.diag([0.0, 200.0])
    w = 2 * np.pi * np.linspace(1.0, 50.0, 100)
    H = receptance(w, K[None], M[None], D=D[None])[0]
    assert _rel(H, _direct(w, M, K, None, D)) < RECON
