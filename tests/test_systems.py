"""Forward models against analytic truth and physical invariants."""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.systems import random_system

F = np.linspace(0.5, 120.0, 300)


def test_chain_fixed_free_stiffness():
    M, K = bd.chain([1, 2, 3], [10, 20, 30], grounded=(True, False))
    np.testing.assert_array_equal(M, np.diag([1, 2, 3]))
    np.testing.assert_array_equal(K, [[30, -20, 0], [-20, 50, -30], [0, -30, 30]])


def test_chain_free_free_has_rigid_body_mode():
    M, K = bd.chain([1.0] * 6, [1e5] * 5, grounded=(False, False))
    np.testing.assert_allclose(K @ np.ones(6), 0.0, atol=1e-9)


def test_chain_rejects_wrong_spring_count():
    with pytest.raises(ValueError, match="springs must hold 3"):
        bd.chain([1, 1, 1], [1, 1], grounded=(True, False))


def test_modal_damping_gives_requested_ratios():
    s = bd.seed_4dof(zeta=0.02)
    _, zeta = s.modes()
    np.testing.assert_allclose(zeta, 0.02, rtol=1e-10)


def test_seed_6dof_damping_ratios_match_the_seed_text():
    # The seed (Sec. 2.3.2) lists 0.41 %, 0.79 %, 1.12 %, 1.37 %, 1.53 % for C = 5e-5 K.
    _, zeta = bd.seed_6dof().modes()
    np.testing.assert_allclose(zeta[1:] * 100, [0.41, 0.79, 1.12, 1.37, 1.53], atol=0.006)
    assert abs(zeta[0]) < 1e-6  # rigid-body mode


def test_proportional_damping_modes_are_real():
    M, K = bd.chain([1.0, 2.0, 1.5], [1e5, 2e5, 1e5], grounded=(True, False))
    C = bd.proportional_damping(M, K, 0.5, 1e-5)
    wn = bd.System(M, K).natural_frequencies() * 2 * np.pi
    _, zeta = bd.System(M, K, C).modes()
    np.testing.assert_allclose(zeta, 0.5 / (2 * wn) + 1e-5 * wn / 2, rtol=1e-8)


@pytest.mark.parametrize("seed", range(5))
def test_frf_is_reciprocal_and_passive(seed):
    s = random_system(4, seed=seed)
    H = s.frf(F)
    np.testing.assert_allclose(H, np.swapaxes(H, 1, 2), rtol=1e-10, atol=1e-15)
    # Passivity: the power absorbed, Re(v^H f) = -ω Im(x^H ... ) ≥ 0  <=>  -Imag H is PSD.
    herm = -(H - np.conj(np.swapaxes(H, 1, 2))) / 2j
    assert np.linalg.eigvalsh(herm).min() > -1e-12 * np.abs(H).max()


def test_frf_matches_modal_superposition():
    # Eq. 5 of the seed: H = Σ_r [ψ ψᵀ/(a_r(jω − λ_r)) + c.c.] from the first-order form.
    s = random_system(3, seed=7)
    n = s.n
    A = np.block([[np.zeros((n, n)), s.M], [s.M, s.C]])
    B = np.block([[-s.M, np.zeros((n, n))], [np.zeros((n, n)), s.K]])
    lam, Z = np.linalg.eig(np.linalg.solve(A, -B))
    w = 2 * np.pi * F
    H = np.zeros((F.size, n, n), complex)
    for r in range(2 * n):
        z = Z[:, r]
        a = z @ A @ z
        psi = z[n:]
        H += np.outer(psi, psi)[None] / (a * (1j * w[:, None, None] - lam[r]))
    np.testing.assert_allclose(s.frf(F), H, rtol=1e-8, atol=1e-14)


def test_kinds_are_powers_of_jw():
    s = bd.seed_4dof()
    w = 2 * np.pi * F
    Hr = s.frf(F)
    np.testing.assert_allclose(s.frf(F, "mobility"), 1j * w[:, None, None] * Hr)
    np.testing.assert_allclose(s.frf(F, "accelerance"), -(w**2)[:, None, None] * Hr)


def test_structural_and_frequency_dependent_L():
    M, K = bd.chain([1.0, 1.0], [1e5, 1e5])
    D = 0.01 * K
    extra = lambda w: (1e-4 * w**2)[:, None, None] * np.eye(2)  # noqa: E731
    s = bd.System(M, K, D=D, L_extra=extra)
    L = s.L(F)
    np.testing.assert_allclose(L, D + 1e-4 * ((2 * np.pi * F) ** 2)[:, None, None] * np.eye(2))
    np.testing.assert_allclose(np.linalg.inv(s.frf(F)).imag, L, rtol=1e-9, atol=1e-6)


def test_system_rejects_bad_shapes():
    with pytest.raises(ValueError, match="K must have shape"):
        bd.System(np.eye(2), np.eye(3))


@pytest.mark.parametrize(
    ("M", "match"),
    [
        (np.diag([1.0, -1.0]), "M must be positive definite"),
        (np.diag([1.0, 0.0]), "M must be positive definite"),
        (np.array([[1.0, 0.5], [0.0, 1.0]]), "M must be symmetric"),
        (np.array([[1.0, np.nan], [np.nan, 1.0]]), "M must be finite"),
    ],
)
def test_system_rejects_a_mass_that_is_not_symmetric_positive_definite(M, match):
    with pytest.raises(ValueError, match=match):
        bd.System(M, np.eye(2))


@pytest.mark.parametrize("zeta", [-0.01, [0.02, -0.02], np.nan, [0.02, 0.02, 0.02]])
def test_modal_damping_rejects_bad_ratios(zeta):
    M, K = bd.chain([1.0, 1.0], [1e5, 1e5])
    with pytest.raises(ValueError, match="zeta"):
        bd.modal_damping(M, K, zeta)


@pytest.mark.parametrize(
    ("kw", "name"), [({"zeta": -0.02}, "zeta"), ({"k": 0.0}, "k"), ({"m": -1.0}, "m")]
)
def test_seed_4dof_rejects_non_physical_parameters(kw, name):
    with pytest.raises(ValueError, match=name):
        bd.seed_4dof(**kw)


def test_modal_damping_gives_each_mode_its_ratio():
    M, K = bd.chain([1.0, 2.0, 1.5], [1e5, 2e5, 1e5])
    zeta = np.array([0.01, 0.03, 0.05])
    _, z = bd.System(M, K, bd.modal_damping(M, K, zeta)).modes()
    np.testing.assert_allclose(np.sort(z), zeta, rtol=1e-9)
