"""The model engine (bayesdsm.model): registry, forward Jacobian, whitening, fit, DataTree."""

import numpy as np
import pytest

from bayesdsm.criticism import _model as m
from bayesdsm.criticism import critique as cr
from bayesdsm.criticism.delay import ChannelDelay
from bayesdsm.criticism.freqdep import FrequencyDependentDamping
from bayesdsm.criticism.gain import ChannelGain
from bayesdsm.criticism.leakage import Leakage
from bayesdsm.criticism.mass_loading import MassLoading
from bayesdsm.criticism.structural import StructuralDamping
from bayesdsm.criticism.unmeasured import UnmeasuredMode
from bayesdsm.model import damping
from bayesdsm.model.forward import FRFModel, Misfit
from bayesdsm.model.layout import Layout
from bayesdsm.model.noise_model import DiagonalNoise, PerLine
from bayesdsm.posterior.laplace import frf_mode
from bayesdsm.posterior.likelihood import FRFLikelihood
from bayesdsm.systems import random_system

#: Double-precision identities on matrices of condition ~1e4: round-off only.
EXACT = 1e-8
#: Central differences with a relative step 1e-6 of order-one parameters: truncation
#: ~1e-12·H''' and round-off ~1e-16/1e-6 relative; 1e-6 leaves two decades of margin.
FD_TOL = 1e-6


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.fixture
def sys3():
    return random_system(3, seed=5)


@pytest.fixture
def band(sys3):
    fn = sys3.natural_frequencies()
    return np.linspace(0.6 * fn[0], 1.25 * fn[-1], 90)


# --- the damping registry --------------------------------------------------------------
def test_registry_L_phi_and_basis_match_direct_formulas(rng):
    w = np.linspace(3.0, 300.0, 7)
    C, D = (a @ a.T for a in rng.standard_normal((2, 3, 3)))
    coef = rng.standard_normal((3, 3, 3))
    direct = {
        "viscous": w[:, None, None] * C,
        "structural": np.broadcast_to(D, (7, 3, 3)),
        "viscous+structural": w[:, None, None] * C + D,
        "poly": coef[0] + w[:, None, None] * coef[1] + (w**2)[:, None, None] * coef[2],
    }
    mats = {"C": C[None], "D": D[None], "L_coef": coef[None]}
    for name, L in direct.items():
        dm = damping.get(name)
        order = 2 if dm.poly else None
        np.testing.assert_allclose(dm.L(mats, w)[0], L, rtol=1e-13, atol=0)
        # the DSM basis is Imag φ of the damping blocks at σ = 0
        phis = [f for b, c in dm.blocks(order) for f in damping.phi(b, c, 1j * w, w)]
        np.testing.assert_array_equal(dm.basis(w, order), np.stack(phis, axis=1).imag)
    s = 2.0 + 1j * w
    np.testing.assert_array_equal(damping.phi("K", 1, s, w)[0], np.ones(7))
    np.testing.assert_allclose(damping.phi("M", 1, s, w)[0], (2.0 + 1j * w) ** 2, rtol=1e-15)
    np.testing.assert_array_equal(damping.phi("C", 1, s, w)[0], s)
    np.testing.assert_array_equal(damping.phi("D", 1, s, w)[0], 1j * np.ones(7))
    np.testing.assert_allclose(damping.phi("L_coef", 3, s, w)[2], 1j * w**2, rtol=1e-15)
    with pytest.raises(ValueError, match="damping model"):
        damping.get("coulomb")


def test_registry_net_damping_and_projection():
    w = np.array([1.0, 3.0])
    C = np.diag([1.0, -3.0])
    assert damping.get("viscous").net({"C": C}, w) == pytest.approx(-4.0)
    proj = damping.project({"M": np.eye(2), "C": C})
    assert np.linalg.eigvalsh(proj["C"]).min() > 0
    assert np.array_equal(proj["M"], np.eye(2))


# --- forward model and its analytic Jacobian -------------------------------------------
def _central(fun, theta, h=1e-6):
    cols = []
    for k in range(theta.size):
        step = np.zeros_like(theta)
        step[k] = h * max(1.0, abs(theta[k]))
        cols.append((fun(theta + step) - fun(theta - step)) / (2 * step[k]))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("model", list(damping.MODELS))
@pytest.mark.parametrize("sigma", [0.0, 2.5])
def test_forward_jacobian_matches_central_differences(sys3, band, model, sigma, rng):
    dm = damping.get(model)
    order = 2 if dm.poly else None
    lay = Layout(3, (("K", 1), ("M", 1), *dm.blocks(order)), False)
    w = 2 * np.pi * band
    mats = {"K": sys3.K, "M": sys3.M, "C": sys3.C, "D": 0.02 * sys3.K}
    mats["L_coef"] = np.stack([0.01 * sys3.K, sys3.C, 1e-4 * sys3.C])
    scale = lay.block_scale(lay.pack(mats))
    u = lay.pack(mats) / scale
    for elements, synthesis in (("upper", "modal"), ("all", "solve")):
        fm = FRFModel(lay, w, sigma, elements=elements, synthesis=synthesis)

        def H(v, fm=fm):
            return fm.receptance(lay.unpack((v * scale)[None]))[0]

        J = fm.jacobian(fm.receptance(lay.unpack((u * scale)[None]), full=True)[0]) * scale
        assert rel(J, _central(H, u)) < FD_TOL


def _effect_case(cls, sys3, band, sigma):
    H = sys3.frf(band)
    data, _ = cr._data(H, band, None, {"exponential_window_tau_s": 1 / sigma} if sigma else {})
    eff = cls(data, (1,))
    xb = m.base_x(sys3.M, sys3.K, sys3.C, data)
    extra = {
        ChannelGain: [1.3],
        ChannelDelay: [0.4],
        MassLoading: [0.05],
        StructuralDamping: 0.1 * np.ones(data.nt),
        FrequencyDependentDamping: 0.1 * np.ones(2 * data.nt),
        UnmeasuredMode: np.r_[0.2 * np.ones(3), 0.1 * np.ones(3), np.log(50.0), np.log(0.03)],
        Leakage: [np.log(2.0)],
        m.Effect: [],
    }[cls]
    return eff, np.concatenate([xb, extra])


@pytest.mark.parametrize(
    "cls",
    [
        m.Effect,
        ChannelGain,
        ChannelDelay,
        MassLoading,
        StructuralDamping,
        FrequencyDependentDamping,
        UnmeasuredMode,
        Leakage,
    ],
)
@pytest.mark.parametrize("sigma", [0.0, 2.0])
def test_effect_jacobian_matches_central_differences(sys3, band, cls, sigma):
    # Base columns analytic, the effect's own columns analytic (gain, delay, mass
    # loading, structural, freqdep) or forward differences (unmeasured, leakage: those
    # have FD_STEP-sized truncation, ~1e-7 relative, hence the looser bound for them).
    eff, x = _effect_case(cls, sys3, band, sigma)
    J = eff.jacobian_H(x)
    fd = _central(lambda v: eff.forward(v[None])[0], x)
    nb = 3 * eff.data.nt
    assert rel(J[..., :nb], fd[..., :nb]) < (1e-4 if cls is Leakage else FD_TOL)
    if eff.n_extra:
        tol = 1e-4 if cls in (UnmeasuredMode, Leakage) else FD_TOL
        assert rel(J[..., nb:], fd[..., nb:]) < tol


# --- error model: a general per-line whitening ----------------------------------------
def test_diagonal_whitening_as_a_per_line_factor_gives_the_same_normal_equations(sys3, band, rng):
    H = sys3.frf(band)
    H = H + 1e-3 * np.abs(H) * rng.standard_normal(H.shape)
    lay = Layout(3, (("K", 1), ("M", 1), ("C", 1)), False)
    w = 2 * np.pi * band
    noise = DiagonalNoise(1e-3 * np.abs(H))
    fm = FRFModel(lay, w, elements="all")
    diag = Misfit(fm, H.reshape(band.size, -1), noise.whitening())
    full = Misfit(fm, H.reshape(band.size, -1), PerLine(noise.whitening().factor()))
    theta = lay.pack({"K": sys3.K, "M": sys3.M, "C": sys3.C}) * 1.001
    A1, g1 = diag.normal_equations(theta)
    A2, g2 = full.normal_equations(theta)
    np.testing.assert_allclose(A2, A1, rtol=1e-12, atol=1e-12 * np.abs(A1).max())
    np.testing.assert_allclose(g2, g1, rtol=1e-12, atol=1e-12 * np.abs(g1).max())
    np.testing.assert_allclose(full.residuals(theta), diag.residuals(theta), rtol=1e-13)
    # and both are JᵀJ, Jᵀr of the explicit Jacobian
    J, r = diag.jacobian(theta), diag.residuals(theta)[0]
    np.testing.assert_allclose(A1, J.T @ J, rtol=1e-10, atol=1e-10 * np.abs(A1).max())
    np.testing.assert_allclose(g1, J.T @ r, rtol=1e-10, atol=1e-10 * np.abs(g1).max())


# --- the shared fit: exact noise-free recovery ------------------------------------------
def test_shared_fit_recovers_M_K_C_exactly_for_identify(sys3, band):
    H = sys3.frf(band)
    w = 2 * np.pi * band
    lay = Layout(3, (("K", 1), ("M", 1), ("C", 1)), False)
    lik = FRFLikelihood(H, w, 1e-3 * np.abs(H), lay, w[[0, -1]])
    truth = lay.pack({"K": sys3.K, "M": sys3.M, "C": sys3.C})
    start = truth * (1 + 0.02 * np.cos(np.arange(truth.size)))
    theta, _ = frf_mode(lik, start)
    mats = lay.unpack(theta)
    for name, a in (("K", sys3.K), ("M", sys3.M), ("C", sys3.C)):
        assert rel(mats[name], a) < EXACT


def test_shared_fit_recovers_M_K_C_and_the_gain_of_a_criticism_effect(sys3, band):
    H = sys3.frf(band)
    H[:, 1, :] *= 1.3
    data, _ = cr._data(H, band, None, {})
    eff = ChannelGain(data, (1,))
    truth = np.concatenate([m.base_x(sys3.M, sys3.K, sys3.C, data), [1.3]])
    start = truth * (1 + 0.02 * np.cos(np.arange(truth.size)))
    fit = m.fit(eff, [start])
    assert fit.success
    M, K, C = (a[0] for a in m.base_mats(fit.x[None], data))
    for got, a in ((M, sys3.M), (K, sys3.K), (C, sys3.C)):
        assert rel(got, a) < EXACT
    assert abs(fit.x[-1] - 1.3) < EXACT


# --- one DataTree builder -------------------------------------------------------------
def test_laplace_datatree_reports_not_converged_when_the_fit_hit_its_iteration_limit(sys3, band, rng):
    H = sys3.frf(band)
    H = H + 1e-3 * np.abs(H) * (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape))
    data, x0 = cr._data(H, band, None, {})
    eff = m.Effect(data)
    trees = {}
    for max_iter in (1, 100):
        f = m.fit(eff, [x0 * (1 + 0.05 * np.cos(np.arange(x0.size)))], max_iter=max_iter)
        X, r2 = m.draw(f, np.random.default_rng(0), 40, False)
        run = cr._Run(eff, f, X, r2, np.zeros(band.size), 0.0)
        trees[max_iter] = cr._identification(run)
    assert not trees[1].converged and trees[100].converged
    for t in trees.values():
        assert t.idata.attrs["method"] == "laplace"
        assert "tolerance" in t.idata.attrs["converged_means"]
