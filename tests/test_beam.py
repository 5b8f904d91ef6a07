"""The FE beam against Euler-Bernoulli analytic truth and physical invariants."""

import numpy as np
import pytest
import scipy.linalg as sla

import bayesdsm as bd
from bayesdsm.beam import fe_beam

# Free-free Euler-Bernoulli roots of cos(βL) cosh(βL) = 1 (tabulated values).
BETA_L = np.array([4.730040745, 7.853204624, 10.99560784])


def _analytic_omegas(p):
    EI = p["youngs_modulus_Pa"] * p["width_m"] * p["thickness_m"] ** 3 / 12.0
    rhoA = p["density_kg_m3"] * p["width_m"] * p["thickness_m"]
    return BETA_L**2 * np.sqrt(EI / (rhoA * p["length_m"] ** 4))


def test_beta_l_roots_are_roots():
    # Guards the tabulated truth itself: cos(x) cosh(x) = 1 to its 9-10 digits; an error
    # δ in x changes the left side by about δ·cosh(x), hence the scaling.
    assert np.all(np.abs(np.cos(BETA_L) * np.cosh(BETA_L) - 1.0) < 1e-8 * np.cosh(BETA_L))


def test_two_rigid_body_modes():
    b = fe_beam()
    lam = sla.eigh(b.system.K, b.system.M, eigvals_only=True)
    assert np.all(np.abs(lam[:2]) < 1e-8 * lam[2])
    assert lam[2] > 0
    x = np.repeat(b.nodes, 2)
    translation = np.tile([1.0, 0.0], b.nodes.size)
    rotation = np.where(np.arange(x.size) % 2 == 0, x, 1.0)  # w = x, θ = 1
    scale = np.abs(b.system.K).max()
    np.testing.assert_allclose(b.system.K @ translation, 0.0, atol=1e-10 * scale)
    np.testing.assert_allclose(b.system.K @ rotation, 0.0, atol=1e-10 * scale)


@pytest.mark.parametrize("damping", ["light", "cld"])
def test_mass_and_rotary_inertia(damping):
    b = fe_beam(damping=damping)
    p = b.params
    rhoA = p["density_kg_m3"] * p["width_m"] * p["thickness_m"]
    L = p["length_m"]
    u = np.tile([1.0, 0.0], b.nodes.size)
    # Rigid rotation about the centre: w = x - L/2, θ = 1. Cubic shape functions
    # represent it exactly, so the consistent mass integrates ρA∫(x - L/2)² dx exactly.
    r = np.where(np.arange(u.size) % 2 == 0, np.repeat(b.nodes, 2) - L / 2, 1.0)
    np.testing.assert_allclose(u @ b.system.M @ u, rhoA * L, rtol=1e-12)
    np.testing.assert_allclose(r @ b.system.M @ r, rhoA * L**3 / 12, rtol=1e-12)
    assert p["mass_kg"] == pytest.approx(rhoA * L)


def test_flexible_frequencies_converge_to_euler_bernoulli():
    errs = []
    for ne in (4, 8, 16, 32, 64):
        b = fe_beam(points=2, n_elements=ne)
        lam = sla.eigh(b.system.K, b.system.M, eigvals_only=True)
        errs.append(np.sqrt(lam[2:5]) / _analytic_omegas(b.params) - 1.0)
    errs = np.array(errs)
    # Conforming elements with consistent mass: Rayleigh-Ritz upper bounds, error O(h^4)
    # (a factor 16 per halving asymptotically; >= 10 leaves room before the asymptote).
    assert np.all(errs > 0)
    assert np.all(errs[1:-1] / errs[2:] > 10)
    assert np.all(errs[-1] < 1e-6)


def test_default_beam_first_mode_matches_the_seed_damped_beam():
    # Sec. 3.2.2.3: first flexible mode 443.6 rad/s; the chosen thickness (13.6 mm, rounded)
    # puts the Euler-Bernoulli value within 0.2 % of it.
    w = 2 * np.pi * fe_beam().system.natural_frequencies()
    assert w[2] == pytest.approx(443.6, rel=2e-3)


@pytest.mark.parametrize("points", [6, 12])
def test_measured_dofs_are_translations_at_equally_spaced_points(points):
    b = fe_beam(points=points)
    L = b.params["length_m"]
    assert b.measured.shape == (points,)
    assert np.all(b.measured % 2 == 0)
    np.testing.assert_allclose(b.nodes[b.measured // 2], b.positions)
    np.testing.assert_allclose(b.positions, (np.arange(points) + 0.5) * L / points)


def test_matrices_symmetric_and_frf_reciprocal_and_mirror_symmetric():
    b = fe_beam()
    for A in (b.system.M, b.system.K, b.system.C, b.system.D):
        np.testing.assert_array_equal(A, A.T)
    f = np.linspace(5.0, 500.0, 97)
    H = b.frf(f)
    scale = np.abs(H).max()
    np.testing.assert_allclose(H, np.swapaxes(H, 1, 2), atol=1e-10 * scale)
    # Uniform free-free beam, points symmetric about the centre: H_ij = H_(5-i)(5-j).
    np.testing.assert_allclose(H, H[:, ::-1, ::-1], atol=1e-8 * scale)


def test_frf_is_the_submatrix_of_the_full_inverse():
    b = fe_beam(damping="cld", n_elements=12)
    f = np.linspace(1.0, 800.0, 41)
    full = np.linalg.inv(b.system.S(f))
    np.testing.assert_allclose(
        b.frf(f), full[:, b.measured][:, :, b.measured], rtol=1e-9, atol=1e-12 * np.abs(full).max()
    )
    np.testing.assert_allclose(
        b.frf(f, kind="accelerance"), -((2 * np.pi * f) ** 2)[:, None, None] * b.frf(f), rtol=1e-12
    )


@pytest.mark.parametrize("damping", ["light", "cld"])
def test_measured_dynamic_stiffness_is_passive(damping):
    # The inverse of a sub-matrix of a passive H has PSD Imag part (-Imag H is PSD and
    # stays so on a principal sub-matrix and through inversion).
    b = fe_beam(damping=damping)
    f = np.linspace(2.0, 700.0, 200)
    L = np.linalg.inv(b.frf(f)).imag
    ev = np.linalg.eigvalsh(0.5 * (L + np.swapaxes(L, 1, 2)))
    assert np.all(ev > -1e-9 * np.abs(ev).max(axis=1, keepdims=True))


def test_cld_damping_is_non_proportional_and_heavier():
    light, cld = fe_beam(), fe_beam(damping="cld")
    lam, phi = sla.eigh(light.system.K, light.system.M)
    flex = phi[:, 2:8]
    Cm = flex.T @ light.system.C @ flex
    Dm = flex.T @ cld.system.D @ flex
    x = np.repeat(light.nodes, 2)
    rigid = np.stack(
        [np.tile([1.0, 0.0], light.nodes.size), np.where(np.arange(x.size) % 2 == 0, x, 1.0)], axis=1
    )
    C = light.system.C
    np.testing.assert_allclose(C @ rigid, 0.0, atol=1e-12 * np.abs(C).max())
    off = lambda A: np.abs(A - np.diag(np.diag(A))).max() / np.abs(np.diag(A)).max()  # noqa: E731
    assert off(Cm) < 1e-10  # modal damping: diagonal in the undamped modes
    assert off(Dm) > 0.05  # partial coverage couples the modes
    _, z_light = light.system.modes()
    _, z_cld = cld.system.modes()
    np.testing.assert_allclose(z_light[2:6], 0.005, rtol=1e-6)
    assert np.all(z_cld[2:6] > 2 * z_light[2:6])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_elements": 50}, "multiple of 2\\*points"),
        ({"points": 0}, "points"),
        ({"damping": "heavy"}, "damping"),
        ({"length": -1.0}, "length"),
        ({"zeta": -0.1}, "zeta"),
        ({"cld_span": (0.7, 0.1)}, "cld_span"),
    ],
)
def test_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fe_beam(**kwargs)


def test_frf_validates_freqs():
    with pytest.raises(ValueError, match="freqs"):
        fe_beam().frf(np.array([0.0, 1.0]))
    assert isinstance(fe_beam().system, bd.System)
